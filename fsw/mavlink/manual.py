"""The manual-control input of one vehicle's MAVLink endpoint: MANUAL_CONTROL (69), a pilot's sticks (PX4:
src/modules/mavlink/mavlink_receiver.cpp handle_message_manual_control, which publishes manual_control_input
for commander's manual-control checks and the POSCTL / ALTCTL flight tasks; MAVSDK's ManualControl plugin,
manual_control_impl.cpp, sends it).

Interface: :class:`ManualInput` ``(link)``: ``handlers()`` for MANUAL_CONTROL. Each valid message for this
system (``target`` 0 or the vehicle's system id) becomes one :class:`~fsw.interface.ManualSticks` and goes to
the port's ``manual_control`` (a stream: never acked). The switch into POSCTL (main mode 3) and ALTCTL (main
mode 2) is DO_SET_MODE (:mod:`fsw.mavlink.commands`), refused without sticks in the last COM_RC_LOSS_T.

PX4's convention, each axis over 1000: x pitch stick (+ forward), y roll stick (+ right), r yaw stick (+
clockwise seen from above, as PX4 reads it), z throttle 0..1000 with 500 the centre (PX4 maps z/1000·2 − 1 for
compatibility; MAVSDK's ``set_manual_control_input`` sends its z in 0..1 times 1000), so ``throttle`` in
[-1, 1] with 0 the hover; a z below 0 is taken as full down. An axis sent as INT16_MAX (MAVLink's "invalid")
is centred.

Bad input changes nothing: x, y or r outside −1000..1000 or z above 1000 is ignored with a WARNING STATUSTEXT
naming the field (at most one per reason per simulated second: a stick stream repeats its mistake).
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fsw.interface import ManualSticks
from fsw.mavlink.link import Link, SpacedWarnings

AXIS_INVALID = 32767        # INT16_MAX: "this axis is invalid" (MAVLink)
AXIS_FULL = 1000.0


class Refused(ValueError):
    """A MANUAL_CONTROL message that is ignored; the message is the STATUSTEXT's reason."""


def _axis(value: int, name: str) -> float:
    if value == AXIS_INVALID:
        return 0.0
    if not -AXIS_FULL <= value <= AXIS_FULL:
        raise Refused(f"{name} = {value} outside -1000..1000")
    return value / AXIS_FULL


def decode(msg: Any) -> ManualSticks:
    """MANUAL_CONTROL -> the sticks in PX4's convention (module docstring); raises :class:`Refused`."""
    if msg.z == AXIS_INVALID:
        throttle = 0.0
    elif msg.z > AXIS_FULL:
        raise Refused(f"z = {msg.z} above 1000 (throttle: 0..1000, 500 the centre)")
    else:
        throttle = max(-1.0, msg.z / AXIS_FULL * 2.0 - 1.0)
    return ManualSticks(pitch=_axis(msg.x, "x"), roll=_axis(msg.y, "y"), throttle=throttle, yaw=_axis(msg.r, "r"))


class ManualInput:
    """MANUAL_CONTROL of one endpoint; see the module docstring."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self._warnings = SpacedWarnings(link)
        self.accepted = 0
        self.refused = 0

    def handlers(self) -> dict[str, Callable[[Any], None]]:
        return {"MANUAL_CONTROL": self._take}

    def _take(self, msg: Any) -> None:
        if msg.target not in (0, self.link.system_id):
            return      # another vehicle's sticks
        try:
            sticks = decode(msg)
        except Refused as why:
            self.refused += 1
            self._warnings.warn(f"MANUAL_CONTROL ignored: {why}")
            return
        self.accepted += 1
        self.link.port.manual_control(sticks)

