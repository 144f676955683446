"""The parameter watch: a parameter set over MAVLink takes effect at the start of the next tick.

Interface: :class:`ParamWatch` ``(params, reconfigure)``; ``poll()`` (called by the tick before the
rate groups run) calls every ``reconfigure(params)`` of the components, in order, when the
:class:`~fsw.params.ParamStore`'s ``version`` moved since the last poll. Each component re-derives
there what it took from the table (its effective settings) and keeps its history; a component
that reads a parameter from the table at every use needs nothing. The table's launch-only
parameters (``ParamDef.launch_only``: the estimator's) are taken at launch and by no reconfigure.
"""
from __future__ import annotations

from typing import Callable, Sequence

from fsw.params import ParamStore

Reconfigure = Callable[[ParamStore], None]


class ParamWatch:
    """Re-derives the components' settings after a parameter change."""

    def __init__(self, params: ParamStore, reconfigure: Sequence[Reconfigure]) -> None:
        self.params = params
        self.reconfigure = tuple(reconfigure)
        self._seen = params.version

    def poll(self) -> None:
        if self.params.version == self._seen:
            return
        self._seen = self.params.version
        for reconfigure in self.reconfigure:
            reconfigure(self.params)
