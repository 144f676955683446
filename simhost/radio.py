"""The simulated inter-vehicle radio: simhost owns it, the vehicles only transmit and receive.

A frame sent on one control tick is delivered on the next to every other
vehicle within ``range_m`` (true centre-to-centre distance, m). No vehicle ever
reads another's memory: a neighbour's state reaches it only as a NeighborMsg.

Interface: ``RadioLink(n_vehicles, range_m)``; ``deliver(sent, pos)`` takes the frames sent
this tick by any subset of the vehicles (a vehicle whose rate group hangs sends none): a
sequence of NeighborMsg, each sender known by its ``sender_id`` (vehicle i has id i, its
row of ``pos``), or a mapping from sender index to its frame. It returns, for every vehicle
in the order of ``pos`` (N×3, ENU m), the frames of the others in range, in sender order.
``RadioLink.adjacency(pos, range_m)`` is the link graph.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from fsw.interface import NeighborMsg


class RadioLink:
    def __init__(self, n_vehicles: int, range_m: float) -> None:
        self.range_m = range_m
        self.n_vehicles = n_vehicles
        self._no_self = ~np.eye(n_vehicles, dtype=bool)

    def deliver(self, sent: Sequence[NeighborMsg] | Mapping[int, NeighborMsg],
                pos: np.ndarray) -> list[tuple[NeighborMsg, ...]]:
        """What each vehicle (in the order of ``pos``) receives of the frames in ``sent``, which
        may come from any subset of the vehicles (see the module docstring)."""
        by_sender = self._by_sender(sent)
        if not by_sender or self.n_vehicles == 1:          # nobody sent, or nobody else to hear it
            return [() for _ in range(len(pos))]
        dist = np.linalg.norm(pos[:, None, :] - pos[None], axis=2)
        links = (dist <= self.range_m) & self._no_self
        senders = sorted(by_sender)
        return [tuple(by_sender[j] for j in senders if links[i, j]) for i in range(len(pos))]

    def _by_sender(self, sent: Sequence[NeighborMsg] | Mapping[int, NeighborMsg]) -> dict[int, NeighborMsg]:
        """The frames keyed by sender index; a sender outside the link, or twice, is an error."""
        if isinstance(sent, Mapping):
            by_sender = dict(sent)
        else:
            by_sender = {}
            for msg in sent:
                if msg.sender_id in by_sender:
                    raise ValueError(f"vehicle {msg.sender_id} sent two radio frames on one tick")
                by_sender[msg.sender_id] = msg
        for index in by_sender:
            if not 0 <= index < self.n_vehicles:
                raise ValueError(f"radio frame from vehicle {index}: the link has vehicles 0..{self.n_vehicles - 1}")
        return by_sender

    @staticmethod
    def adjacency(pos: np.ndarray, range_m: float) -> np.ndarray:
        """The link graph's 0/1 adjacency for positions N×3."""
        dist = np.linalg.norm(pos[:, None, :] - pos[None], axis=2)
        return ((dist <= range_m) & ~np.eye(len(pos), dtype=bool)).astype(int)
