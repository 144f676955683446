"""The mission protocol of one vehicle's MAVLink endpoint: upload, download, clear, set-current and the
mission's progress (PX4: src/modules/mavlink/mavlink_mission.cpp; the MAVLink mission microservice).

Interface: :class:`MissionProtocol` ``(link)``:
- ``handlers()``: the received message types it answers (MISSION_COUNT, MISSION_ITEM_INT,
  MISSION_REQUEST_LIST, MISSION_REQUEST_INT, MISSION_CLEAR_ALL, MISSION_SET_CURRENT, and the legacy float
  MISSION_ITEM / MISSION_REQUEST, refused as PX4 and MAVSDK use the _INT forms);
- ``stores``: mission_type -> :class:`ItemStore` (0 the mission, 1 ``fence``, 2 ``rally``);
- ``items``: the mission as last accepted (:class:`MissionItem`, x and y in degE7); ``preload(waypoints)``
  the mission the vehicle was launched with, so a ground station downloads what it flies;
- ``check_upload_timeout(t_s)``: an upload silent for MISSION_TRANSFER_TIMEOUT_S is refused;
- ``send_current(snap)`` (the MISSION_CURRENT stream) and ``send_events(snap)`` (MISSION_CURRENT on a
  change, MISSION_ITEM_REACHED for every item up to the waypoint reached, DO items included: MAVSDK waits
  for every seq).

Each mission_type is stored on its own: 0 MISSION here, 1 FENCE and 2 RALLY in
:mod:`fsw.mavlink.fence_rally` (uploading one leaves the others alone; MISSION_CLEAR_ALL with
MAV_MISSION_TYPE_ALL 255 clears all three). Every MISSION_ACK, MISSION_COUNT, MISSION_REQUEST_INT and
MISSION_ITEM_INT carries the transfer's mission_type; an item of another type than its upload is refused
(MAV_MISSION_ERROR), as PX4 does. A bad item refuses the upload with its MAV_MISSION_RESULT and a
STATUSTEXT, and keeps what was stored before.
An accepted mission reaches the flight software as ENU waypoints, per-leg cruise speeds (DO_CHANGE_SPEED)
and an end action (NAV_RTL: return, NAV_LAND: land, else hold at the last waypoint, as PX4).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from fsw.guidance.mission import BACK_TO_DEFAULT
from fsw.mavlink.geo import enu_to_lla, lla_to_enu
from fsw.mavlink.link import SEV_WARNING, Link, Vec3, VehicleSnapshot, message_sender

# MAV_MISSION_RESULT
MISSION_ACCEPTED, MISSION_ERROR, MISSION_UNSUPPORTED_FRAME, MISSION_UNSUPPORTED = 0, 1, 2, 3
MISSION_NO_SPACE, MISSION_INVALID_PARAM1, MISSION_INVALID_PARAM2 = 4, 6, 7
MISSION_INVALID_PARAM5, MISSION_INVALID_PARAM6, MISSION_INVALID_PARAM7 = 10, 11, 12
MISSION_INVALID_SEQUENCE = 13
MISSION_MAX_ITEMS = 500
MISSION_NAV_WITH_POSITION = frozenset({16, 22})       # NAV_WAYPOINT, NAV_TAKEOFF: go to the port
MISSION_COMMANDS = frozenset({16, 22, 20, 178, 21})   # + NAV_RTL, DO_CHANGE_SPEED, NAV_LAND
FRAME_GLOBAL_ABS = frozenset({0, 5})                  # GLOBAL, GLOBAL_INT: z is AMSL
FRAME_GLOBAL_REL = frozenset({3, 6})                  # GLOBAL_RELATIVE_ALT(_INT): z above home
FRAME_MISSION = 2
# DO_CHANGE_SPEED: param1 speed type (0 air, 1 ground: both the horizontal cruise speed of a multicopter;
# 2 climb, 3 descent: not adjustable here), param2 m/s, -1 no change, -2 back to the default.
SPEED_TYPES_CRUISE, SPEED_TYPES = frozenset({0, 1}), frozenset({0, 1, 2, 3})
SPEED_NO_CHANGE, SPEED_DEFAULT = -1.0, -2.0      # the flight software limits the rest to MPC_XY_VEL_MAX
MISSION_STATE_NONE, MISSION_STATE_NOT_STARTED, MISSION_STATE_ACTIVE, MISSION_STATE_COMPLETE = 1, 2, 3, 5
MISSION_TRANSFER_TIMEOUT_S = 5.0
MISSION_TYPE_MISSION, MISSION_TYPE_FENCE, MISSION_TYPE_RALLY, MISSION_TYPE_ALL = 0, 1, 2, 255


@dataclass(frozen=True, slots=True)
class MissionItem:
    """One stored mission item, as MISSION_ITEM_INT carries it (x, y in degE7)."""

    seq: int
    frame: int
    command: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float


class ItemStore(Protocol):
    """One mission_type's stored items: the per-item check (MAV_MISSION_RESULT and the STATUSTEXT, or None),
    the whole list's check once the last item arrived, and the commit of an accepted list."""

    mission_type: int
    items: tuple[MissionItem, ...]

    def item_error(self, item: MissionItem) -> tuple[int, str] | None: ...

    def list_error(self, items: tuple[MissionItem, ...]) -> tuple[int, str] | None: ...

    def commit(self, items: tuple[MissionItem, ...]) -> None: ...


@dataclass(slots=True)
class _Upload:
    sender: tuple[int, int]
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_rx_s: float = 0.0
    mission_type: int = MISSION_TYPE_MISSION


class _MissionStore:
    """mission_type 0: the mission itself (the checks and commit of :class:`MissionProtocol`)."""

    mission_type = MISSION_TYPE_MISSION

    def __init__(self, protocol: MissionProtocol) -> None:
        self.protocol = protocol

    @property
    def items(self) -> tuple[MissionItem, ...]:
        return self.protocol.items

    def item_error(self, item: MissionItem) -> tuple[int, str] | None:
        error = _item_error(item)
        return None if error is None else (error, f"Mission item {item.seq} rejected (error {error})")

    def list_error(self, items: tuple[MissionItem, ...]) -> tuple[int, str] | None:
        return None

    def commit(self, items: tuple[MissionItem, ...]) -> None:
        self.protocol._commit_mission(items)


class MissionProtocol:
    """The mission microservice of one endpoint; see the module docstring."""

    def __init__(self, link: Link) -> None:
        from fsw.mavlink.fence_rally import FenceItems, RallyItems   # they import this module's items

        self.link = link
        self.items: tuple[MissionItem, ...] = ()
        self.fence = FenceItems(link)
        self.rally = RallyItems(link)
        self.stores: dict[int, ItemStore] = {MISSION_TYPE_MISSION: _MissionStore(self),
                                             MISSION_TYPE_FENCE: self.fence, MISSION_TYPE_RALLY: self.rally}
        self._upload: _Upload | None = None
        self._reached_sent: set[int] = set()
        self._last_mission_seq: int | None = None

    def handlers(self) -> dict[str, Callable[[Any], None]]:
        return {"MISSION_COUNT": self._on_mission_count, "MISSION_ITEM_INT": self._on_mission_item_int,
                "MISSION_REQUEST_LIST": self._on_mission_request_list,
                "MISSION_REQUEST_INT": self._on_mission_request_int, "MISSION_REQUEST": self._on_mission_request,
                "MISSION_ITEM": self._on_mission_item, "MISSION_CLEAR_ALL": self._on_mission_clear_all,
                "MISSION_SET_CURRENT": self._on_mission_set_current}

    def preload(self, waypoints_enu_m: tuple[Vec3, ...]) -> None:
        """The mission the vehicle was launched with, as NAV_WAYPOINT items (frame
        GLOBAL_RELATIVE_ALT_INT, z above the origin), so a ground station downloads what it flies."""
        items = []
        for seq, enu in enumerate(waypoints_enu_m):
            lat_deg, lon_deg, _ = enu_to_lla(self.link.origin, *enu)
            items.append(MissionItem(seq, 6, 16, 1, (0.0, 0.0, 0.0, math.nan), round(lat_deg * 1e7),
                                     round(lon_deg * 1e7), float(enu[2])))
        self.items = tuple(items)
        self._reached_sent = set()
        self._last_mission_seq = None

    # ---- mission progress --------------------------------------------------------------------
    def _nav_seqs(self, snap: VehicleSnapshot) -> tuple[int, ...]:
        """Item seq of each port waypoint: the uploaded NAV items with a position, or the
        identity when the mission came from launch rather than over MAVLink."""
        if self.items:
            return tuple(it.seq for it in self.items if it.command in MISSION_NAV_WITH_POSITION)
        return tuple(range(snap.mission_count))

    def _total_items(self, snap: VehicleSnapshot) -> int:
        return len(self.items) if self.items else snap.mission_count

    def _item_seq(self, snap: VehicleSnapshot, waypoint: int) -> int:
        nav = self._nav_seqs(snap)
        if not nav:
            return 0
        return nav[min(max(waypoint, 0), len(nav) - 1)]

    def _mission_state(self, snap: VehicleSnapshot) -> int:
        nav = self._nav_seqs(snap)
        if not nav:
            return MISSION_STATE_NONE
        if len(nav) - 1 in snap.mission_items_reached:      # the last waypoint (some may have been skipped)
            return MISSION_STATE_COMPLETE
        if snap.state in ("CRUISE", "WAYPOINT_TRACK") or snap.mission_items_reached:
            return MISSION_STATE_ACTIVE
        return MISSION_STATE_NOT_STARTED

    def send_current(self, snap: VehicleSnapshot) -> None:
        self.link.mav.mission_current_send(self._item_seq(snap, snap.mission_seq), self._total_items(snap),
                                       self._mission_state(snap))

    def send_events(self, snap: VehicleSnapshot) -> None:
        if self._last_mission_seq is not None and snap.mission_seq != self._last_mission_seq:
            self.send_current(snap)
        self._last_mission_seq = snap.mission_seq
        nav = self._nav_seqs(snap)
        total = self._total_items(snap)
        for waypoint in sorted(set(snap.mission_items_reached)):
            if not 0 <= waypoint < len(nav):
                continue
            # The waypoint and the DO items that follow it (MAVSDK waits for every seq).
            end = nav[waypoint + 1] if waypoint + 1 < len(nav) else total
            for seq in range(0 if waypoint == 0 else nav[waypoint], end):
                if seq not in self._reached_sent:
                    self._reached_sent.add(seq)
                    self.link.mav.mission_item_reached_send(seq)

    # ---- missions ----------------------------------------------------------------------------
    def _mission_ack(self, sender: tuple[int, int], result: int, mission_type: int = 0) -> None:
        self.link.mav.mission_ack_send(sender[0], sender[1], result, mission_type)

    def _on_mission_count(self, msg: Any) -> None:
        sender, mtype = message_sender(msg), msg.mission_type
        store = self.stores.get(mtype)
        if store is None:
            self._mission_ack(sender, MISSION_UNSUPPORTED, mtype)
        elif msg.count > MISSION_MAX_ITEMS:
            self._mission_ack(sender, MISSION_NO_SPACE, mtype)
        elif msg.count == 0:
            self._upload = None
            store.commit(())
            self._mission_ack(sender, MISSION_ACCEPTED, mtype)
        else:
            self._upload = _Upload(sender, msg.count, last_rx_s=self.link.now_s, mission_type=mtype)
            self.link.mav.mission_request_int_send(sender[0], sender[1], 0, mtype)

    def _on_mission_item_int(self, msg: Any) -> None:
        upload = self._upload
        if upload is None or message_sender(msg) != upload.sender:
            return
        upload.last_rx_s = self.link.now_s
        mtype = upload.mission_type
        expected = len(upload.items)
        if msg.mission_type != mtype:
            self._refuse(upload, (MISSION_ERROR, f"Mission item {msg.seq} of mission_type {msg.mission_type} "
                                                 f"in an upload of mission_type {mtype}"))
            return
        if msg.seq != expected:
            # A repeated item (our request was lost or late): ask again for the one we need.
            self.link.mav.mission_request_int_send(upload.sender[0], upload.sender[1], expected, mtype)
            return
        item = MissionItem(msg.seq, msg.frame, msg.command, msg.autocontinue,
                           (msg.param1, msg.param2, msg.param3, msg.param4), msg.x, msg.y, msg.z)
        store = self.stores[mtype]
        error = store.item_error(item)
        if error is not None:
            self._refuse(upload, error)
            return
        upload.items.append(item)
        if len(upload.items) < upload.count:
            self.link.mav.mission_request_int_send(upload.sender[0], upload.sender[1], len(upload.items), mtype)
            return
        self._upload = None
        items = tuple(upload.items)
        error = store.list_error(items)
        if error is not None:
            self._refuse(upload, error)
            return
        store.commit(items)
        self._mission_ack(upload.sender, MISSION_ACCEPTED, mtype)

    def _refuse(self, upload: _Upload, error: tuple[int, str]) -> None:
        """End the upload with its MAV_MISSION_RESULT and a STATUSTEXT; what was stored stays."""
        self._upload = None
        self.link.text(SEV_WARNING, error[1])
        self._mission_ack(upload.sender, error[0], upload.mission_type)

    def _on_mission_item(self, msg: Any) -> None:
        """Legacy float MISSION_ITEM: PX4 and MAVSDK use MISSION_ITEM_INT only."""
        if self._upload is not None and message_sender(msg) == self._upload.sender:
            mtype, self._upload = self._upload.mission_type, None
            self._mission_ack(message_sender(msg), MISSION_UNSUPPORTED, mtype)

    def check_upload_timeout(self, t_s: float) -> None:
        if self._upload is not None and t_s - self._upload.last_rx_s > MISSION_TRANSFER_TIMEOUT_S:
            self._mission_ack(self._upload.sender, MISSION_ERROR, self._upload.mission_type)
            self._upload = None

    def _commit_mission(self, items: tuple[MissionItem, ...]) -> None:
        self.items = items
        self._reached_sent = set()
        self._last_mission_seq = None
        self.link.port.set_mission(tuple(self._item_enu(it) for it in items if it.command in MISSION_NAV_WITH_POSITION),
                              _leg_speeds(items), _end_action(items))

    def _item_enu(self, item: MissionItem) -> Vec3:
        alt_m = item.z + self.link.origin.alt_m if item.frame in FRAME_GLOBAL_REL else item.z
        return lla_to_enu(self.link.origin, item.x * 1e-7, item.y * 1e-7, alt_m)

    def _on_mission_request_list(self, msg: Any) -> None:
        sender, store = message_sender(msg), self.stores.get(msg.mission_type)
        self.link.mav.mission_count_send(sender[0], sender[1], len(store.items) if store is not None else 0,
                                         msg.mission_type)

    def _on_mission_request_int(self, msg: Any) -> None:
        sender, mtype = message_sender(msg), msg.mission_type
        store = self.stores.get(mtype)
        if store is None or not 0 <= msg.seq < len(store.items):
            self._mission_ack(sender, MISSION_INVALID_SEQUENCE, mtype)
            return
        item = store.items[msg.seq]
        current = 1 if mtype == MISSION_TYPE_MISSION and item.seq == self._item_seq(
            self.link.snapshot(), self.link.snapshot().mission_seq) else 0
        self.link.mav.mission_item_int_send(sender[0], sender[1], item.seq, item.frame, item.command, current,
                                        item.autocontinue, *item.params, item.x, item.y, item.z, mtype)

    def _on_mission_request(self, msg: Any) -> None:
        """Legacy MISSION_REQUEST (float items): refused, as MAVSDK expects MISSION_ITEM_INT."""
        self._mission_ack(message_sender(msg), MISSION_UNSUPPORTED, msg.mission_type)

    def _on_mission_clear_all(self, msg: Any) -> None:
        mtype = msg.mission_type
        if mtype != MISSION_TYPE_ALL and mtype not in self.stores:
            self._mission_ack(message_sender(msg), MISSION_UNSUPPORTED, mtype)
            return
        self._upload = None
        for store_type, store in self.stores.items():
            if mtype in (MISSION_TYPE_ALL, store_type):
                store.commit(())
        self._mission_ack(message_sender(msg), MISSION_ACCEPTED, mtype)

    def _on_mission_set_current(self, msg: Any) -> None:
        """Jump to item ``seq``: the port flies the first waypoint at or after it; the MISSION_CURRENT
        naming it goes out once the flight software has taken it (the next update). An item that
        does not exist is refused with a STATUSTEXT and the unchanged MISSION_CURRENT."""
        snap = self.link.snapshot()
        nav = self._nav_seqs(snap)
        waypoint = next((i for i, seq in enumerate(nav) if seq >= msg.seq), None)
        if not 0 <= msg.seq < self._total_items(snap) or waypoint is None:
            self.link.text(SEV_WARNING, f"Set current mission item {msg.seq}: no such waypoint")
            self.send_current(snap)
            return
        self.link.port.set_current(waypoint)


def _leg_speeds(items: tuple[MissionItem, ...]) -> tuple[float, ...]:
    """The cruise speed each NAV waypoint's leg changes to (m/s; NaN none, 0 back to the default),
    from the DO_CHANGE_SPEED items met on the way to it; () when the mission changes none."""
    legs: list[float] = []
    pending = math.nan
    for item in items:
        if item.command == 178 and round(item.params[0]) in SPEED_TYPES_CRUISE:
            speed = item.params[1]
            if speed == SPEED_DEFAULT:
                pending = BACK_TO_DEFAULT
            elif speed > 0.0:
                pending = speed
        elif item.command in MISSION_NAV_WITH_POSITION:
            legs.append(pending)
            pending = math.nan
    return tuple(legs) if any(not math.isnan(v) for v in legs) else ()


def speed_value_ok(speed: float) -> bool:
    """DO_CHANGE_SPEED's param2: a speed (finite, positive m/s), SPEED_NO_CHANGE or SPEED_DEFAULT."""
    return speed in (SPEED_NO_CHANGE, SPEED_DEFAULT) or (math.isfinite(speed) and speed > 0.0)


def _end_action(items: tuple[MissionItem, ...]) -> str:
    """What the mission does at its last waypoint, as PX4: return home if a NAV_RTL follows it, land
    there if a NAV_LAND does, otherwise hold there (PX4 loiters at the end of a mission)."""
    nav = [i for i, item in enumerate(items) if item.command in MISSION_NAV_WITH_POSITION]
    after = {item.command for item in items[nav[-1] + 1:]} if nav else set()
    if 20 in after:
        return "rtl"
    return "land" if 21 in after else "hold"


def _item_error(item: MissionItem) -> int | None:
    """The MAV_MISSION_RESULT refusing an item, or None if it is acceptable."""
    if item.command not in MISSION_COMMANDS:
        return MISSION_UNSUPPORTED
    if item.command == 178:
        if not (math.isfinite(item.params[0]) and round(item.params[0]) in SPEED_TYPES):
            return MISSION_INVALID_PARAM1
        if not speed_value_ok(item.params[1]):
            return MISSION_INVALID_PARAM2
    if item.command in (20, 178):     # NAV_RTL, DO_CHANGE_SPEED: no position
        ok_frames = FRAME_GLOBAL_ABS | FRAME_GLOBAL_REL | {FRAME_MISSION}
        return None if item.frame in ok_frames else MISSION_UNSUPPORTED_FRAME
    if item.frame not in FRAME_GLOBAL_ABS | FRAME_GLOBAL_REL:
        return MISSION_UNSUPPORTED_FRAME
    if not -900_000_000 <= item.x <= 900_000_000:
        return MISSION_INVALID_PARAM5
    if not -1_800_000_000 <= item.y <= 1_800_000_000:
        return MISSION_INVALID_PARAM6
    if not math.isfinite(item.z):
        return MISSION_INVALID_PARAM7
    return None
