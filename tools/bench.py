"""Two micro-benchmarks beside ``fsil bench`` (which flies the targets' configurations, their floors, RotorPy and
the breakdown per component: ``make bench``):

    .venv/bin/python tools/bench.py [--repeat N]            # the rerun recording's cost
    .venv/bin/python tools/bench.py --codec [--repeat N]    # the CAN codec's cost per tick

The first flies debris3d in memory with its rerun recording off and on, side by side (runs alternated, best of N
each): the wall time of the run and of the sinks' end (the recording is sent and written there), the ratio
on/off, and the one-time cost of importing rerun in a process (not in the ratio: the first recording of a
process pays it once).

``--codec``: the CAN ICD codec alone, the hot path of every bus run: one point-mass second of sensor samples
(100 IMU samples of each of two IMUs, 50 baro, 10 GPS fixes of each of two receivers, 10 battery) encoded and
decoded, best of N, in µs per tick, and the share of it the samples' end-to-end CRC-8 takes (``crc8`` over the
same bytes, timed alone).
"""
from __future__ import annotations

import argparse
import time

import tempfile
from pathlib import Path

from simhost.runner import LockstepRunner
from simhost.scenario import load_scenario
from simhost.sinks.base import SinkSet

def rerun_overhead(path: str, repeat: int) -> None:
    """Print the wall time of ``path`` flown with its rerun recording off and on, and the ratio."""
    started = time.perf_counter()
    import rerun  # noqa: F401  (timed: the one-time import a process pays for its first recording)
    import_s = time.perf_counter() - started
    from simhost.sinks.rerun_sink import RerunSink
    scenario = load_scenario(path)
    best = {"off": float("inf"), "on": float("inf"), "end": float("inf")}
    cpu = {"off": float("inf"), "on": float("inf")}      # this process's CPU s (all threads: rerun's too)
    size_mb = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeat):
            for mode in ("off", "on"):
                target = Path(tmp) / f"run{k}.rrd"
                sinks = SinkSet([RerunSink(target)] if mode == "on" else [])
                runner = LockstepRunner(scenario)
                start, start_cpu = time.perf_counter(), time.process_time()
                record = runner.run(sinks=sinks)
                ending = time.perf_counter()
                sinks.end(record)
                best[mode] = min(best[mode], time.perf_counter() - start)
                cpu[mode] = min(cpu[mode], time.process_time() - start_cpu)
                if mode == "on":
                    best["end"] = min(best["end"], time.perf_counter() - ending)
                if mode == "on":
                    size_mb = target.stat().st_size / 1e6
    ratio = best["on"] / best["off"]
    print(f"\n{path} rerun recording: off {best['off']:.2f} s, on {best['on']:.2f} s wall "
          f"({record.sim_time_s:.1f} s simulated, {size_mb:.1f} MB): on/off {ratio:.3f} "
          f"(+{100 * (ratio - 1):.1f} %); the recording's own time (sent and written at the end) "
          f"{best['end']:.2f} s = {100 * best['end'] / best['off']:.1f} % of the run off; CPU off "
          f"{cpu['off']:.2f} s, on {cpu['on']:.2f} s: on/off {cpu['on'] / cpu['off']:.3f}; "
          f"importing rerun once per process {import_s:.2f} s")


def codec_cost(repeat: int) -> None:
    """See the module docstring (``--codec``)."""
    from fsw.icd import codec as icd_codec
    from fsw.interface import BaroSample, BatterySample, GpsFix, ImuSample
    records = []
    for k in range(100):
        t = k * 0.01
        records += [ImuSample(i, t, k, (0.1, -0.2, 9.8), (0.01, 0.02, -0.03)) for i in (1, 2)]
        if k % 2 == 0:
            records.append(BaroSample(1, t, k, 8.0 + 0.001 * k))
        if k % 10 == 0:
            records += [GpsFix(i, t, k, (1.0, 2.0, 8.0), (0.5, 0.0, 0.1), 3, 12, 0.7, 1.2, 0.2) for i in (1, 2)]
            records.append(BatterySample(1, t, k, 16.0, 5.0, 0.8))
    codec = icd_codec.IcdCodec()
    best = float("inf")
    frames: list = []
    for _ in range(repeat):
        decoder = codec.decoder()
        start = time.perf_counter()
        frames = [m for r in records for m in codec.encode(r)]
        for m in frames:
            decoder.decode(m)
        best = min(best, time.perf_counter() - start)
    line = f"codec: {len(records)} samples, {len(frames)} frames a second: {best / 100 * 1e6:.0f} us per tick"
    crc8 = getattr(icd_codec, "crc8", None)
    if crc8 is not None:
        payload = [bytes(m.data) for m in frames]
        crc_best = float("inf")
        for _ in range(repeat):
            start = time.perf_counter()
            for data in payload:
                crc8(data)
            crc_best = min(crc_best, time.perf_counter() - start)
        # each sample's CRC is computed once by the encoder and once by the decoder over its frames' bytes
        line += f"; the CRC-8 {2 * crc_best / 100 * 1e6:.1f} us of it ({2 * crc_best / best:.1%})"
    print(line)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--codec", action="store_true", help="the CAN codec's cost per tick, and its CRC's")
    args = parser.parse_args()
    if args.codec:
        codec_cost(max(args.repeat, 5))
    else:
        rerun_overhead("scenarios/debris3d.toml", args.repeat)


if __name__ == "__main__":
    main()
