"""fsil's pytest plugin: the ``sil`` fixture, lockstep flights in a user's own test suite.

Registered as the ``fsil`` plugin of pytest's ``pytest11`` entry-point group, so installing fsil
turns it on (``-p no:fsil`` turns it off; ``-p simhost.testing.pytest_plugin`` loads it from a
checkout that is not installed).

Interface: the ``sil`` fixture is a factory,

    sil(scenario, *, seed=None, faults=(), params=None, mavlink=None, operator=True,
        fsw_process=False) -> simhost.testing.Flight

with the keywords of :class:`~simhost.testing.flight.Flight`. A relative scenario path is read from
pytest's rootdir (the directory of the suite's pytest.ini or pyproject.toml), so a suite flies the
same files from any working directory. Every flight a test starts is closed at its teardown, passed
or failed, and a failed test's report gains a section ``fsil flights``: each flight's case, its
simulated time, the states visited and the faults latched.

Importing this module imports pytest only; the simulator is loaded when a test first asks for ``sil``
(the plugin is loaded by every pytest run where fsil is installed).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterator

import pytest

if TYPE_CHECKING:
    from simhost.testing.flight import Flight

_FLIGHTS = pytest.StashKey[list]()     # the flights a test started, on its item


def _resolve(scenario: Any, rootdir: Path) -> Any:
    """A relative scenario path from the rootdir; a Scenario object or an absolute path as given."""
    if isinstance(scenario, (str, Path)) and not Path(scenario).is_absolute():
        return rootdir / scenario
    return scenario


@pytest.fixture
def sil(request: pytest.FixtureRequest) -> Iterator[Callable[..., "Flight"]]:
    """A factory of lockstep flights: ``sil("scenarios/mission_single.toml", seed=1,
    faults=["gps:off:0@26.5"])`` starts one and returns its Flight (waits in simulated seconds);
    every flight started is closed at teardown."""
    from simhost.testing.flight import Flight          # the simulator, only when a test flies

    flights: list[Flight] = request.node.stash.setdefault(_FLIGHTS, [])
    rootdir = request.config.rootpath

    def start(scenario: Any, **keywords: Any) -> Flight:
        flight = Flight(_resolve(scenario, rootdir), **keywords)
        flights.append(flight)
        return flight

    yield start
    errors = []
    for flight in reversed(flights):       # every flight is closed, even if one close fails
        try:
            flight.close()
        except Exception as exc:       # noqa: BLE001 - reported after the others are closed
            errors.append(exc)
    if errors:
        raise errors[0]


def _flight_lines(flight: "Flight") -> list[str]:
    case = flight.case
    lines = [f"{case.scenario.name} (seed {case.seed}, faults {[f.describe() for f in case.faults]}"
             f"{', injected ' + str([f.describe() for f in flight.injected]) if flight.injected else ''}) "
             f"at t = {flight.t_s:.2f} s"]
    for vehicle in case.scenario.vehicle_ids:
        faults = [f"{f['t_s']:.2f} s {f['fault_id']}/{f['detector']}/{f['source']}" for f in flight.faults(vehicle)]
        lines.append(f"  v{vehicle}: states {' > '.join(flight.states(vehicle))}; faults {faults or 'none'}")
    return lines


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Any:
    """A failed test that flew gets a report section with each flight's story so far (made before the
    teardown closes the flights)."""
    report = yield
    flights = item.stash.get(_FLIGHTS, None)
    if report.when == "call" and report.failed and flights:
        report.sections.append(("fsil flights", "\n".join(line for f in flights for line in _flight_lines(f))))
    return report
