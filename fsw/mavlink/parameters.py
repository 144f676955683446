"""The parameter protocol of one vehicle's MAVLink endpoint (PX4: src/modules/mavlink/mavlink_parameters.cpp;
the MAVLink parameter microservice), over the flight software's parameter table (:mod:`fsw.params`).

Interface: :class:`Parameters` ``(link)``; ``handlers()``: PARAM_REQUEST_LIST (every parameter, in name
order: a parameter's index is its position in that order), PARAM_REQUEST_READ (by index or name) and
PARAM_SET.

Parameters are sent as MAV_PARAM_TYPE_REAL32, or INT32 (bits in the float field, as PX4) for the
table's integer parameters; a PARAM_SET of either type is accepted for either. An accepted PARAM_SET
is answered with the PARAM_VALUE (twice: the answer, then PX4's change broadcast); for a launch-only
parameter (``ParamDef.launch_only``, PX4's reboot_required) a STATUSTEXT (INFO) follows:
"NAME: applies at the next launch" (one chunk: at most 48 bytes). A refused value (out of range) gets a
STATUSTEXT with the table's reason and the unchanged PARAM_VALUE; an unknown name a STATUSTEXT.
"""
from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from fsw.mavlink.link import SEV_INFO, SEV_WARNING, Link
from fsw.params import LAUNCH_ONLY, PARAM_TABLE

PARAM_TYPE_REAL32, PARAM_TYPE_INT32 = 9, 6
_INT_PARAM_TYPES = frozenset({1, 2, 3, 4, 5, 6})   # uint8..int32: value packed bit-for-bit in the float


class Parameters:
    """The parameter microservice of one endpoint; see the module docstring."""

    def __init__(self, link: Link) -> None:
        self.link = link
        self._param_names = tuple(sorted(link.port.params.as_dict()))   # index = position in name order

    def handlers(self) -> dict[str, Callable[[Any], None]]:
        return {"PARAM_REQUEST_LIST": self._on_param_request_list, "PARAM_REQUEST_READ": self._on_param_request_read,
                "PARAM_SET": self._on_param_set}

    def _send_param(self, name: str) -> None:
        value = float(self.link.port.params[name])
        param_type = PARAM_TYPE_REAL32
        if _is_integer_param(name):     # INT32, its bits carried in the float field (PX4, MAVSDK)
            param_type = PARAM_TYPE_INT32
            value = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        self.link.mav.param_value_send(name.encode("ascii"), value, param_type,
                                   len(self._param_names), self._param_names.index(name))

    def _on_param_request_list(self, msg: Any) -> None:
        for name in self._param_names:
            self._send_param(name)

    def _on_param_request_read(self, msg: Any) -> None:
        if msg.param_index >= 0:
            if msg.param_index < len(self._param_names):
                self._send_param(self._param_names[msg.param_index])
            return
        name = _param_id(msg.param_id)
        if name in self._param_names:
            self._send_param(name)

    def _on_param_set(self, msg: Any) -> None:
        name = _param_id(msg.param_id)
        if name not in self._param_names:
            self.link.text(SEV_WARNING, f"Param {name} unknown")
            return
        value = msg.param_value
        if msg.param_type in _INT_PARAM_TYPES:
            value = float(struct.unpack("<i", struct.pack("<f", value))[0])
        try:
            self.link.port.params.set(name, value)
        except ValueError as error:        # ParamError is a ValueError
            self.link.text(SEV_WARNING, f"Param refused: {error}")
            self._send_param(name)
            return
        # The answer to the PARAM_SET, then the change notification PX4 also broadcasts (MAVSDK's
        # parameter subscriptions may fire on it; its Failure plugin still does not follow a change
        # reliably, see tools/missions/README.md).
        self._send_param(name)
        self._send_param(name)
        if name in LAUNCH_ONLY:     # stored, used from the next launch (PX4's reboot_required)
            self.link.text(SEV_INFO, f"{name}: applies at the next launch")


def _is_integer_param(name: str) -> bool:
    spec = PARAM_TABLE.get(name)
    return spec is not None and spec.integer


def _param_id(raw: Any) -> str:
    text = raw.decode("ascii", "replace") if isinstance(raw, (bytes, bytearray)) else str(raw)
    return text.split("\x00", 1)[0]
