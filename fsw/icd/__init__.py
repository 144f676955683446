"""The CAN interface control document (ICD): a DBC file and its codec.

Interface:

- ``fsil.dbc`` (this package's data file) is the ICD itself: every message on a vehicle's
  CAN bus (classic CAN 2.0A, 11-bit ids, at most 8 data bytes, 1 Mbit/s, one bus per
  vehicle), with its id, length, sender, receivers, cycle time (``GenMsgCycleTime``, ms),
  and every signal's bit layout, scaling, unit and range. Signals are little-endian.
  :func:`load_database` loads it with cantools.
- :mod:`fsw.icd.codec`: :class:`~fsw.icd.codec.IcdCodec` encodes the typed messages of
  :mod:`fsw.interface` (and the ICD's own SYNC, ACK, motor, ESC and heartbeat records) into
  python-can ``can.Message`` lists; :class:`~fsw.icd.codec.Decoder` takes ``can.Message``
  objects one at a time and returns the decoded records, reassembling multi-frame samples
  (IMU accel + gyro + E2E, the four GPS parts, MAG1 and BAT1 + E2E), checking each sensor sample's
  end-to-end CRC-8, and rejecting malformed or corrupted frames with :class:`~fsw.icd.codec.IcdError`.
- :mod:`fsw.icd.busload`: the bus load per vehicle, computed from the DBC and its cycle
  times with the worst-case (bit-stuffed) classic-CAN frame length.

Units: SI as in :mod:`fsw.interface` (m, m/s, m/s², rad/s, N, V, A); times on the bus are
lockstep tick numbers, one tick = 0.01 s of simulated time (the SYNC tick signal's scale).
The ids, rates, scalings and bus load are tabulated in ``docs/can-icd.md``.
"""
from __future__ import annotations

from importlib.resources import as_file, files

import cantools
from cantools.database.can import Database

DBC_RESOURCE = "fsil.dbc"


def load_database(path: str | None = None) -> Database:
    """The ICD as a cantools database: ``path`` if given, else the ``fsil.dbc`` shipped here."""
    if path is not None:
        return cantools.database.load_file(path, database_format="dbc", strict=True)
    with as_file(files(__name__) / DBC_RESOURCE) as dbc_path:
        return cantools.database.load_file(str(dbc_path), database_format="dbc", strict=True)
