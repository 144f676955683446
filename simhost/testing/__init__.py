"""fsil's test harness for users' own suites: a lockstep flight steered in simulated time.

Interface (every time and deadline in simulated seconds):

- :class:`~simhost.testing.flight.Flight` ``(scenario, *, faults=(), seed=None, params=None,
  mavlink=None, operator=True, fsw_process=False)``: starts the run; ``await_state``,
  ``await_event``, ``await_until``, ``await_time``, ``assert_fault``, ``inject``, ``fly_to_end``,
  ``close``; what happened so far in ``states()``, ``faults()``, ``record``.
- :mod:`simhost.testing.pytest_plugin`: the pytest plugin (entry point ``fsil`` in the ``pytest11``
  group, loaded whenever fsil is installed) with the ``sil`` fixture, a factory of flights closed at
  teardown.

Only test code imports this package; fsw never does (it knows nothing of the simulator). The names
above are loaded on first use (PEP 562), so pytest loading the plugin does not load the simulator
until a test asks for ``sil``.
"""
from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from simhost.testing.flight import Flight, summary_without_wall_clock

__all__ = ["Flight", "summary_without_wall_clock"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        return getattr(import_module("simhost.testing.flight"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
