"""The ``fsil`` command.

``fsil run SCENARIO [--seed N] [--fault SPEC]... [--param NAME=VALUE]... [--bus direct|virtual] [--fsw-process]
[--clock lockstep|wall] [--json PATH] [--plot PATH.png] [--candump PATH] [--rerun PATH.rrd|spawn|connect[=URL]]
[--quiet]`` flies a scenario in lockstep
and prints its summary. ``--fault`` takes ``[vN/]UNIT:TYPE[:INSTANCE]@T[+D]`` (see simhost.faults.spec) and may be
repeated. ``--param`` sets one of the flight software's parameters at launch, over the scenario's
``[fsw.params]`` (e.g. the wider timing allowances a free-running flight on a general-purpose host needs:
see simhost.freerun); a name not in the table, or a value outside its range, is refused.
``--fsw-process`` runs one ``python -m fsw`` per vehicle over a socketcand hub on 127.0.0.1, or with
``--can TEMPLATE`` over a rig's own buses (``socketcan:vcan{N}``, ``socketcand:HOST:PORT:CHANNEL{N}`` for a
socketcand daemon; ``{N}`` is the vehicle id).
Exit status: 0 when every check of the scenario passes, 1 when one fails, 2 on bad input, 130 when
interrupted (Ctrl-C: the flight-software processes are stopped first).

``fsil serve SCENARIO [--speed X] [--gcs-port BASE] [--bind-port BASE] [--fsw-process [--can TEMPLATE]]
[--clock lockstep|wall] [--param NAME=VALUE]... [--duration S] [--seed N] [--json PATH] [--tlog DIR]
[--candump PATH] [--rerun PATH.rrd|spawn|connect[=URL]]`` flies the scenario paced to the wall clock with every
vehicle's MAVLink endpoint open (vehicle N: 127.0.0.1:14580+N -> BASE+N), until SIGINT or SIGTERM. Exit status 0
on a clean stop. Its rerun recording is live: sent batch by batch as it flies, with a wall_time timeline.

``fsil inspect PATH.rrd [--json]`` prints what a recording holds (timelines, entities, the flight-phase and
FDIR event log in time order; simhost.rrd_inspect), headless. Exit status 0, 2 on bad input.

``fsil campaign FILE [--workers N] [--scheduler tcp://HOST:PORT | --dask-local] [--db PATH] [--artifacts DIR]
[--junit PATH] [--report DIR] [--resume] [--rerun] [--quiet]`` flies a campaign file's matrix (simhost.campaign): on
a local process pool of N workers (default: the machine's cores), on the Dask scheduler at HOST:PORT, or on a
Dask LocalCluster on 127.0.0.1. Results go to ``--db`` (SQLite, default runs/campaigns/NAME/results.sqlite),
each run's summary (and with ``--rerun`` its .rrd) to ``--artifacts`` (default runs/campaigns/NAME/runs).
``--resume`` skips the runs already in the results file; without it the campaign's old rows are dropped.
A progress line with pass/fail counts goes to stderr, the outcome matrix to stdout (neither with --quiet).
Exit status 0 when every run meets its expectation, 1 when one does not (FAIL, ERROR, TIMEOUT), 2 on bad input.

``fsil bench [--json PATH] [--repeat N] [--only NAME]... [--no-campaign] [--no-memory] [--no-peers]`` flies the
benchmark configurations side by side (simhost.bench): the real-time factor of each against its target, the floor
and RotorPy beside them, the peak memory of a 10-minute recorded swarm flight, the campaign pool's throughput,
and where the time goes per component. Run from the repository's root (it flies ``scenarios/``). Printed, never
asserted: exit status 0 whether or not the targets are met, 2 on bad input.

``--rerun`` (simhost.sinks.rerun_sink): PATH.rrd saves a recording, ``spawn`` starts a viewer, ``connect``
streams to one already running (default rerun+http://127.0.0.1:9876/proxy). Without it rerun is not imported.

Both build what they fly as one :class:`~simhost.case.Case` (scenario, ``--seed``, ``--fault``, ``--param``)
and their outputs as a list of sinks (simhost.sinks) from their flags: the summary always (``--json`` writes
it), then ``run``'s ``--plot`` and ``--candump`` and its table unless ``--quiet``, or ``serve``'s ``--tlog``
and ``--candump``, and either's ``--rerun``; each file written is named on one line ``label: path`` at the end.
"""
from __future__ import annotations

import argparse
import sys
from typing import Sequence

from simhost.can.plants import bus_refusal
from simhost.can.transports import rig_buses
from simhost.case import Case, CaseError
from simhost.faults.spec import FaultSpecError
from simhost.fsw_process import FswProcessOptions
from simhost.runner import LockstepRunner
from simhost.scenario import Scenario, ScenarioError
from simhost.sinks.base import Sink, SinkSet
from simhost.sinks.summary import SummarySink, TableSink

EXIT_PASS, EXIT_FAIL, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse exits 2 itself; keep one path for bad input
        raise _UsageError(f"{self.prog}: {message}")


def _progress_bar(stream):
    def show(t_s: float, total_s: float) -> None:
        frac = 0.0 if total_s <= 0 else min(1.0, t_s / total_s)
        filled = int(30 * frac)
        stream.write(f"\r[{'#' * filled}{'.' * (30 - filled)}] {t_s:7.1f} / {total_s:.1f} s sim")
        stream.flush()
    return show


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="fsil", description="Flight software in the loop: fly fsw against simhost.")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly a scenario in lockstep and print its summary")
    run.add_argument("scenario", help="scenario TOML file")
    run.add_argument("--seed", type=int, help="override the scenario's seed (wind and every random stream)")
    run.add_argument("--fault", action="append", default=[], metavar="SPEC",
                     help="inject a fault: [vN/]UNIT:TYPE[:INSTANCE]@T[+D], e.g. gps:off:1@20 or task:hang:50@30 "
                          "(repeatable; units gps accel gyro baro battery mag task)")
    _add_param_option(run)
    run.add_argument("--bus", choices=("direct", "virtual"), default="direct",
                     help="how the flight software meets the simulator: in memory (direct) or over one "
                          "python-can virtual CAN bus per vehicle with the ICD's frames, SYNC and ACK (virtual)")
    run.add_argument("--fsw-process", action="store_true",
                     help="one flight-software process per vehicle (python -m fsw), over a socketcand hub")
    _add_can_option(run)
    run.add_argument("--clock", choices=("lockstep", "wall"), default="lockstep",
                     help="lockstep (SYNC/ACK, simulated time) or wall (free-running, needs --fsw-process)")
    run.add_argument("--json", metavar="PATH", help="write the JSON summary here")
    run.add_argument("--plot", metavar="PATH.png", help="write a figure of the run here")
    run.add_argument("--candump", metavar="PATH", help="write every CAN frame to a candump log (needs a bus)")
    _add_rerun_option(run)
    run.add_argument("--quiet", action="store_true", help="no progress bar and no table")

    srv = sub.add_parser("serve", help="fly a scenario paced to the wall clock for MAVLink ground stations")
    srv.add_argument("scenario", help="scenario TOML file")
    srv.add_argument("--speed", type=float, default=1.0, help="simulated seconds per wall second (default 1)")
    srv.add_argument("--gcs-port", type=int, default=14540, help="ground-station UDP port of vehicle 0 (+N)")
    srv.add_argument("--bind-port", type=int, default=14580,
                     help="vehicle 0's own UDP port (+N; default 14580 as PX4 SITL)")
    srv.add_argument("--fsw-process", action="store_true", help="one flight-software process per vehicle")
    _add_can_option(srv)
    srv.add_argument("--clock", choices=("lockstep", "wall"), default="lockstep",
                     help="lockstep paced to the wall clock (default) or free-running (needs --fsw-process)")
    _add_param_option(srv)
    srv.add_argument("--duration", type=float, default=None, help="stop after this many simulated seconds")
    srv.add_argument("--seed", type=int, help="override the scenario's seed")
    srv.add_argument("--json", metavar="PATH", help="write the JSON summary here when stopped")
    srv.add_argument("--tlog", metavar="DIR", help="write each vehicle's MAVLink traffic to DIR/vehicleN.tlog")
    srv.add_argument("--candump", metavar="PATH", help="write every CAN frame to a candump log (--fsw-process)")
    _add_rerun_option(srv)

    cmp = sub.add_parser("campaign", help="fly a campaign file's matrix of faulted and nominal runs")
    cmp.add_argument("campaign", help="campaign TOML file (campaigns/)")
    cmp.add_argument("--workers", type=int, default=None,
                     help="local worker processes (default: the machine's cores); with --dask-local, its workers")
    where = cmp.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on the Dask scheduler at this address")
    where.add_argument("--dask-local", action="store_true",
                       help="run on a Dask LocalCluster on 127.0.0.1 (no dashboard)")
    cmp.add_argument("--db", metavar="PATH", help="the SQLite results file (default runs/campaigns/NAME/results.sqlite)")
    cmp.add_argument("--artifacts", metavar="DIR", help="per-run artifacts (default runs/campaigns/NAME/runs)")
    cmp.add_argument("--junit", metavar="PATH", help="write JUnit XML here (one testcase per run)")
    cmp.add_argument("--report", metavar="DIR", help="write the report (Markdown, HTML, PNG plots) here")
    cmp.add_argument("--resume", action="store_true", help="skip the runs already in the results file")
    cmp.add_argument("--rerun", action="store_true", help="keep a rerun recording (.rrd) of every run")
    cmp.add_argument("--quiet", action="store_true", help="no progress line and no outcome table")

    bench = sub.add_parser("bench", help="measure the real-time factors against their targets, and where the time goes")
    bench.add_argument("--json", metavar="PATH", help="write the results as JSON here")
    bench.add_argument("--repeat", type=int, default=3, help="rounds of every flight; each figure their median (default 3)")
    bench.add_argument("--only", action="append", default=[], metavar="NAME",
                       help="only this configuration (repeatable; a share's reference is flown too)")
    bench.add_argument("--no-campaign", action="store_true", help="skip the campaign pool (about 3 minutes)")
    bench.add_argument("--no-memory", action="store_true", help="skip the 10-minute recorded flight")
    bench.add_argument("--no-peers", action="store_true", help="skip RotorPy")

    ins = sub.add_parser("inspect", help="print what a rerun recording holds: timelines, entities, event log")
    ins.add_argument("recording", help="a .rrd file (fsil run/serve --rerun PATH.rrd)")
    ins.add_argument("--json", action="store_true", help="print the report as JSON")
    return p


def _add_rerun_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rerun", metavar="PATH.rrd|spawn|connect[=URL]",
                        help="a rerun.io recording of the run: save it (PATH.rrd), open a viewer (spawn) or "
                             "stream to a running one (connect, default rerun+http://127.0.0.1:9876/proxy)")


def _rerun_sinks(command: str, text: str | None, live: bool) -> list[Sink]:
    """The rerun sink ``--rerun`` asks for (none without it: rerun is then never imported)."""
    if text is None:
        return []
    from simhost.sinks.rerun_sink import RerunSink, RerunTarget
    try:
        target = RerunTarget.parse(text)
    except ValueError as exc:
        raise _UsageError(f"fsil {command}: --rerun {exc}") from None
    return [RerunSink(target, wall_time=live)]


def _add_can_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--can", metavar="TEMPLATE",
                        help="with --fsw-process: the rig's own CAN buses instead of a private socketcand hub, "
                             "{N} = vehicle id: socketcan:vcan{N} or socketcand:HOST:PORT:CHANNEL{N}")


def _check_can(command: str, args: argparse.Namespace, scenario: Scenario) -> None:
    if args.can is None:
        return
    if not args.fsw_process:
        raise _UsageError(f"fsil {command}: --can {args.can}: the buses are for flight-software processes: "
                          "add --fsw-process")
    try:
        rig_buses(args.can, scenario.vehicle_ids)
    except ValueError as exc:
        raise _UsageError(f"fsil {command}: --can {exc}") from None


def _add_param_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a flight-software parameter at launch, over the scenario's [fsw.params] "
                             "(repeatable; e.g. FD_WDG_MISSES=30)")


def _run_sinks(args: argparse.Namespace, summary: SummarySink) -> SinkSet:
    """``fsil run``'s outputs from its flags, in the order they are written: the summary (JSON with
    ``--json``), the plot, the candump, and last the table (unless ``--quiet``), which reads the summary."""
    sinks: list[Sink] = [summary]
    if args.plot:
        from simhost.sinks.plot import PlotSink     # matplotlib only when asked for
        sinks.append(PlotSink(args.plot))
    sinks += _bus_sinks(None, args.candump)
    sinks += _rerun_sinks("run", args.rerun, live=False)
    if not args.quiet:
        sinks.append(TableSink(summary))
    return SinkSet(sinks)


def _bus_sinks(tlog_dir: str | None, candump_path: str | None) -> list[Sink]:
    sinks: list[Sink] = []
    if tlog_dir:
        from simhost.sinks.tlog import TlogSink
        sinks.append(TlogSink(tlog_dir))
    if candump_path:
        from simhost.sinks.candump import CandumpSink
        sinks.append(CandumpSink(candump_path))
    return sinks


# fsil serve hands its sinks a batch every 10 simulated ms × this many ticks while it flies (a live
# recording shows the flight 0.1 s behind); fsil run, which nobody watches, hands them one at the end.
SERVE_BATCH_TICKS = 10


def _cmd_run(args: argparse.Namespace) -> int:
    case = Case.from_cli("run", args.scenario, seed=args.seed, fault_texts=args.fault, param_texts=args.param)
    scenario = case.scenario
    _check_can("run", args, scenario)
    if args.clock == "wall" and not args.fsw_process:
        raise _UsageError("fsil run: --clock wall needs --fsw-process (a free-running flight computer "
                          "keeps its own clock in its own process)")
    if args.candump and args.bus == "direct" and not args.fsw_process:
        raise _UsageError("fsil run: --candump records the CAN bus: add --bus virtual or --fsw-process")
    if args.plot is not None and not args.plot.lower().endswith(".png"):
        raise _UsageError(f"fsil run: --plot {args.plot}: must end in .png")
    refusal = bus_refusal(scenario.plant)
    if (args.bus != "direct" or args.fsw_process) and refusal is not None:
        over = "--fsw-process" if args.fsw_process else f"--bus {args.bus}"
        raise _UsageError(f"fsil run: {over}: {scenario.path} flies the {scenario.plant} plant, {refusal}; "
                          "fly it --bus direct")
    show_progress = not args.quiet and sys.stderr.isatty()
    summary = SummarySink(args.json)
    sinks = _run_sinks(args, summary)          # before anything flies: a bad --rerun is refused first
    # A recording shows the CAN bus load: keep the bus log when there is a bus.
    capture = bool(args.candump) or (args.rerun is not None and (args.bus != "direct" or args.fsw_process))
    if args.clock == "wall":
        from simhost.freerun import FreeRunner, FreeRunOptions     # the free-running loop, only when asked for
        runner = FreeRunner(scenario, seed=case.seed, extra_faults=case.extra_faults,
                            capture_buses=capture, options=FreeRunOptions(can_bus=args.can))
    else:
        runner = LockstepRunner(scenario, seed=case.seed, extra_faults=case.extra_faults, bus=args.bus,
                                fsw_process=args.fsw_process, capture_buses=capture,
                                process_options=FswProcessOptions(can_bus=args.can))
    record = runner.run(_progress_bar(sys.stderr) if show_progress else None, sinks)
    if show_progress:
        sys.stderr.write("\n")
    sinks.end(record)
    if not args.quiet:
        for label, written in sinks.outputs():
            print(f"{label}: {written}")
    return EXIT_PASS if summary.summary["passed"] else EXIT_FAIL


def _cmd_serve(args: argparse.Namespace) -> int:
    from simhost.serve import DEFAULT_SERVE_DURATION_S, ServeOptions, serve
    case = Case.from_cli("serve", args.scenario, seed=args.seed, param_texts=args.param)
    scenario = case.scenario
    _check_can("serve", args, scenario)
    if not 0.01 <= args.speed <= 1000.0:
        raise _UsageError(f"fsil serve: --speed {args.speed} is outside [0.01, 1000]")
    if not 1024 <= args.gcs_port <= 65535 - scenario.n_vehicles:
        raise _UsageError(f"fsil serve: --gcs-port {args.gcs_port} is outside [1024, {65535 - scenario.n_vehicles}]")
    if not 1024 <= args.bind_port <= 65535 - scenario.n_vehicles:
        raise _UsageError(f"fsil serve: --bind-port {args.bind_port} is outside [1024, {65535 - scenario.n_vehicles}]")
    refusal = bus_refusal(scenario.plant)
    if refusal is not None and args.fsw_process:
        raise _UsageError(f"fsil serve: --fsw-process: {scenario.path} flies the {scenario.plant} plant, {refusal}; "
                          "serve it in one process")
    if args.candump and not args.fsw_process:
        raise _UsageError("fsil serve: --candump records the CAN bus between processes: add --fsw-process")
    if args.clock == "wall" and not args.fsw_process:
        raise _UsageError("fsil serve: --clock wall needs --fsw-process (a free-running flight computer keeps "
                          "its own clock in its own process)")
    if args.clock == "wall" and args.speed != 1.0:
        raise _UsageError(f"fsil serve: --clock wall runs in real time; --speed {args.speed:g} is not 1")
    duration = args.duration if args.duration is not None else DEFAULT_SERVE_DURATION_S
    if not 0 < duration <= 36_000:
        raise _UsageError(f"fsil serve: --duration {duration} is outside (0, 36000] s")
    options = ServeOptions(speed=args.speed, gcs_port_base=args.gcs_port, bind_port_base=args.bind_port,
                           fsw_process=args.fsw_process, clock=args.clock, can_bus=args.can,
                           duration_s=duration,
                           capture_buses=bool(args.tlog or args.candump or (args.rerun and args.fsw_process)))
    summary = SummarySink(args.json)
    sinks = SinkSet([summary, *_bus_sinks(args.tlog, args.candump), *_rerun_sinks("serve", args.rerun, live=True)],
                    batch_ticks=SERVE_BATCH_TICKS)
    result = serve(case, options, announce=lambda line: print(line, flush=True), sinks=sinks)
    summary.add_section("serve", {"stopped_by": result.stopped_by, "ticks": result.ticks,
                                  "late_ticks": result.late_ticks, "max_lateness_s": result.max_lateness_s,
                                  "speed": args.speed})
    sinks.end(result.record)
    print(f"stopped ({result.stopped_by}) at {result.record.sim_time_s:.2f} s simulated; "
          f"{result.late_ticks} late ticks, max lateness {result.max_lateness_s * 1000:.1f} ms", flush=True)
    for label, written in sinks.outputs():
        print(f"{label}: {written}", flush=True)
    return EXIT_PASS


def _cmd_inspect(args: argparse.Namespace) -> int:
    import json

    from simhost.rrd_inspect import InspectError, format_report, read_recording
    try:
        report = read_recording(args.recording)
    except InspectError as exc:
        raise _UsageError(f"fsil inspect: {exc}") from None
    print(json.dumps(report, indent=1) if args.json else format_report(report))
    return EXIT_PASS


def _cmd_campaign(args: argparse.Namespace) -> int:
    import os
    from pathlib import Path

    from simhost.campaign.engine import Options, run_campaign
    from simhost.campaign.executors import DaskExecutor, LocalPool
    from simhost.campaign.loader import load_campaign
    campaign = load_campaign(args.campaign)
    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    if not 1 <= workers <= 256:
        raise _UsageError(f"fsil campaign: --workers {workers} is outside [1, 256]")
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://")):
        raise _UsageError(f"fsil campaign: --scheduler {args.scheduler}: expected tcp://HOST:PORT")
    if args.scheduler is not None or args.dask_local:
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise _UsageError("fsil campaign: Dask needs the distributed package: pip install distributed") from None
        executor = DaskExecutor(args.scheduler, workers)
    else:
        executor = LocalPool(workers)
    home = Path("runs") / "campaigns" / campaign.name
    options = Options(db=args.db or home / "results.sqlite", artifacts=args.artifacts or home / "runs",
                      resume=args.resume, rerun=args.rerun, junit=args.junit, report=args.report,
                      progress=None if args.quiet else sys.stderr)
    result = run_campaign(campaign, executor, options)
    if not args.quiet:
        from simhost.campaign.report import format_matrix
        print(format_matrix(campaign, result.rows))
        print(f"{campaign.name}: {len(result.rows)} runs ({result.flown} flown, {result.skipped} resumed) in "
              f"{result.wall_s:.1f} s wall: " + ", ".join(f"{o} {n}" for o, n in result.counts.items()))
        for label, written in result.outputs:
            print(f"{label}: {written}")
    return result.exit_code


def _cmd_bench(args) -> int:
    import json
    from pathlib import Path

    from simhost.bench.report import BenchOptions, print_report, run_bench
    if args.repeat < 1:
        raise _UsageError(f"fsil bench: --repeat must be at least 1, got {args.repeat}")
    if not Path("scenarios").is_dir():
        raise _UsageError("fsil bench: no scenarios/ here: run it from the repository's root")
    options = BenchOptions(repeat=args.repeat, only=tuple(args.only), campaign=not args.no_campaign,
                           memory=not args.no_memory, peers=not args.no_peers)
    try:
        result = run_bench(options, say=lambda line: print(line, file=sys.stderr, flush=True))
    except ValueError as exc:
        raise _UsageError(str(exc)) from None
    print_report(result)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=1), encoding="utf-8")
        print(f"json: {args.json}")
    return EXIT_PASS


COMMANDS = {"run": lambda args: _cmd_run(args), "serve": lambda args: _cmd_serve(args),
            "campaign": lambda args: _cmd_campaign(args), "inspect": lambda args: _cmd_inspect(args),
            "bench": lambda args: _cmd_bench(args)}


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except (ScenarioError, FaultSpecError, CaseError, _UsageError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:      # the runner has already stopped its processes and closed its buses
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
