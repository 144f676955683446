"""``fsil bench``: the real-time factors against their targets, side by side in one run, with the floor and a
peer beside them and where the time goes. See :mod:`simhost.bench.report` (the run and its JSON),
:mod:`simhost.bench.configs` (what is flown, and each target), :mod:`simhost.bench.flight` (one flight per
process), :mod:`simhost.bench.stopwatch` (the breakdown), :mod:`simhost.bench.kernel` (the floor),
:mod:`simhost.bench.peers` (RotorPy) and :mod:`simhost.bench.campaign` (the pool's throughput).

Figures are wall-clock measurements: printed, never asserted (``make test`` has no timing assert).
"""
