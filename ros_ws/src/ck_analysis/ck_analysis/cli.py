"""``ckdrive``: run scenarios, analyse, compare and export bags, check the design, reproduce the paper, benchmark.

Every error a user can cause is reported on one line (``error: ...``) with a non-zero exit;
no traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from ck_contract.errors import CkDriveError, ParameterError
from ck_contract.params import SCHEMA
from ck_contract.scenarios import DEFAULT_SCENARIO, PAPER_SCENARIOS, SCENARIO_NAMES, builtin_scenario
from ck_drive.interrupts import interrupts_raise, signal_exit_code

EXIT_FAILED = 1
EXIT_USAGE = 2


class _HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default: the value (a list as its items), ``off`` for a
    flag, ``none`` when unset; unless the help says it itself (``default`` or ``when not given``)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if ("(default" in text or "when not given" in text or action.default is argparse.SUPPRESS
                or (action.nargs == 0 and action.const is None)):
            return text
        if action.option_strings or action.nargs in ("?", "*"):
            if isinstance(action, argparse._StoreTrueAction):
                shown = "off"
            elif action.default is None or action.default == "" or action.default == []:
                shown = "none"
            elif isinstance(action.default, list):
                shown = " ".join(str(item) for item in action.default)
            else:
                shown = "%(default)s"
            return f"{text} (default: {shown})"
        return text


class _Parser(argparse.ArgumentParser):
    """argparse, its usage errors on one line (as every other bad input) with exit code 2."""

    def error(self, message: str) -> NoReturn:
        """Print ``message`` on one line, naming the command and where its options are listed; exit 2."""
        self.exit(EXIT_USAGE, f"error: {self.prog}: {message} ({self.prog} --help lists what each option takes)\n")


def set_item(item: str) -> str:
    """A ``--set`` argument of the form NAME=VALUE, name and value not empty (else a usage error)."""
    name, equals, value = item.partition("=")
    if not equals or not name.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"{item!r}; allowed form is NAME=VALUE")
    return item


def _add_param_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", metavar="FILE", help="ROS 2 parameter YAML over the CK61250 defaults")
    p.add_argument("--set", metavar="NAME=VALUE", action="append", default=[], type=set_item,
                   help="override one parameter (repeat for more)")


def _json_arg(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--json", metavar="FILE", help=f"also write {what} as JSON (fields: docs/metrics.md)")


def _add_foxglove_arg(p: argparse.ArgumentParser, what: str) -> None:
    from ck_drive.foxglove_tap import DEFAULT_HOST, DEFAULT_PORT

    p.add_argument("--foxglove", nargs="?", type=int, const=DEFAULT_PORT, metavar="PORT",
                   help=f"{what} (Foxglove WebSocket on {DEFAULT_HOST}, port {DEFAULT_PORT} by default)")


def _foxglove_tap(port: int | None, parameters: dict | None = None) -> list:
    """The Foxglove server of ``--foxglove PORT`` (started) with the run's ``parameters``, or none."""
    if port is None:
        return []
    from ck_drive.foxglove_tap import FoxgloveTap

    tap = FoxgloveTap(port, parameters=parameters)
    print(f"foxglove: {tap.url}", flush=True)
    return [tap]


def _parser() -> argparse.ArgumentParser:
    from ck_analysis.table import FORMATS
    from ck_drive.run_spec import EXECUTORS
    from ck_drive.version import __version__

    ap = _Parser(prog="ckdrive", description=__doc__.splitlines()[0].replace("``", ""), formatter_class=_HelpFormatter)
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    ap.commands = sub.choices  # type: ignore[attr-defined]  # name -> the command's parser

    def command(name: str, text: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=text, description=text, formatter_class=_HelpFormatter)

    executors = " | ".join(EXECUTORS)
    run = command("run", "run a scenario and record it to one MCAP")
    run.add_argument("scenario", nargs="?", help=f"one of: {', '.join(SCENARIO_NAMES)} "
                                                  f"(when not given: {DEFAULT_SCENARIO}, or the one of --from-bag)")
    run.add_argument("--executor", default="direct", help=executors)
    run.add_argument("--drive", default=None, help="dual (master + slave preload; when not given, or as the "
                                                  "parameters say) | single (one-motor cascade) | single_pid "
                                                  "(the paper's PID)")
    run.add_argument("--scenario-file", default=None, metavar="JSON",
                     help="a scenario of your own (replaces SCENARIO; docs/scenarios.md)")
    run.add_argument("--max-steps", type=int, default=None, metavar="N",
                     help="allow a run of up to N steps (when not given: refuse more than 1000000)")
    run.add_argument("--bag", metavar="PATH", help="bag path (default: bags/<scenario>_<drive>_<executor>_<time>.mcap)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    _json_arg(run, "the summary")
    run.add_argument("--external", metavar="NODE", action="append", default=[],
                     help="composed, processes: do not start NODE (plant, injector, dob, master, slave); wait "
                          "for an outside node in its place (docs/contract.md); repeatable")
    run.add_argument("--from-bag", metavar="BAG", help="rerun the run recorded in BAG: its scenario, drive, "
                                                       "parameters and live parameter changes (--set still applies)")
    run.add_argument("--launch-file", metavar="FILE", help="processes: start the nodes this launch file lists "
                                                           "(default: ck_drive's ckdrive.launch.xml)")
    run.add_argument("--pace", type=float, metavar="FACTOR",
                     help="wall-clock pace (parameter lockstep.pace): 0 = as fast as possible, 1 = real time; "
                          "when not given: lockstep.pace as the parameters say (0 by default)")
    _add_foxglove_arg(run, "serve every recorded topic live to Foxglove")
    _add_param_args(run)

    an = command("analyze", "metrics of a recorded run, from the bag alone")
    an.add_argument("bag", help="the run's MCAP file")
    an.add_argument("--params", metavar="FILE", help="for a bag without ckdrive metadata (ros2 bag record): its "
                                                     "run's parameter file (default: the CK61250 defaults)")
    _json_arg(an, "the metrics")
    an.add_argument("--plots", metavar="DIR", help="write position, error and force figures (PNG) here")

    pl = command("play", "publish a bag's messages on their topics, as ros2 bag play does")
    pl.add_argument("bag", help="the MCAP file to play")
    pl.add_argument("--rate", type=float, default=1.0, help="times real time")
    pl.add_argument("--topics", nargs="+", metavar="TOPIC",
                    help="only these topics, by full name (/ck/plant/joint_states) or relative to the run's "
                         "namespace (plant/joint_states) (default: all)")
    pl.add_argument("--loop", action="store_true", help="play again from the start when done")
    pl.add_argument("--clock", nargs="?", type=float, const=40.0, metavar="HZ",
                    help="publish /clock from the playback time (40 Hz without HZ) instead of the recorded one")
    pl.add_argument("--delay", type=float, default=0.0, metavar="S", help="seconds to wait before each pass")
    _add_foxglove_arg(pl, "also serve the played topics to Foxglove")

    sc = command("scenarios", "list the built-in scenarios, or print one as a --scenario-file to start from")
    sc.add_argument("name", nargs="?", help=f"print this scenario as JSON (one of: {', '.join(SCENARIO_NAMES)}); "
                                            "docs/scenarios.md explains its fields")
    sc.add_argument("--from-bag", metavar="BAG",
                    help="print the scenario the run of this bag played, as the bag recorded it")

    co = command("compare", "metrics of two or more bags side by side, and their traces overlaid")
    co.add_argument("bags", nargs="+", metavar="BAG", help="two or more MCAP files; the first is the reference")
    _json_arg(co, "the comparison")
    co.add_argument("--plots", metavar="DIR", help="write the overlaid error, force and preload figures (PNG) here")

    ex = command("export", "one bag as one table: a row per step, units in the column names")
    ex.add_argument("bag", help="the run's MCAP file")
    ex.add_argument("--format", default="csv", help=f"file format: {', '.join(FORMATS)}")
    ex.add_argument("--out", metavar="FILE", help="output file (default: the bag's path with .csv or .parquet)")
    ex.add_argument("--topics", nargs="+", metavar="TOPIC",
                    help="only these topics, e.g. plant/joint_states master/reference (default: every topic)")

    de = command("design", "gear strength, stiffness, modes, loop margins, tuners")
    _json_arg(de, "every design quantity")
    de.add_argument("--plots", metavar="DIR", help="write Bode figures of every loop break (bode_BREAK.png), "
                                                  "disturbance-rejection and identification figures (PNG) here")
    _add_param_args(de)

    pa = command("paper", "run every test scenario (friction_id aside) for every drive and write report.md, "
                 "report.html")
    pa.add_argument("--out", default="out/paper", metavar="DIR", help="report folder")
    pa.add_argument("--executor", default="direct", help=executors)
    pa.add_argument("--jobs", type=int, default=2, help="runs in parallel")
    pa.add_argument("--no-progress", action="store_true", help="no progress bar")

    st = command("study", "grid or Monte Carlo study: one results-table row per run, summary plots")
    st.add_argument("spec", metavar="SPEC.yaml", help="the study spec (docs/studies.md)")
    st.add_argument("--out", default="out/study", metavar="DIR", help="results.parquet, bags/, plots/, summary.json")
    st.add_argument("--no-bags", action="store_true", help="keep no bags (each run is recorded in memory and analysed)")
    st.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this Dask scheduler's workers")
    st.add_argument("--workers", type=int, default=None, help="local pool size (default: the CPUs available)")
    st.add_argument("--no-progress", action="store_true", help="no progress bar")

    sg = command("strategies", "every preload strategy on the built-in scenarios: table and Pareto plots")
    sg.add_argument("--out", default="out/strategies", metavar="DIR",
                    help="strategies.md, strategies.csv, plots/, results.parquet, bags/")
    sg.add_argument("--scenarios", nargs="+", default=list(PAPER_SCENARIOS), metavar="NAME", help="scenarios to run")
    sg.add_argument("--strategies", nargs="+", default=None, metavar="NAME",
                    help="strategies to compare (default: fixed, adaptive, acceleration_aware, load_release)")
    sg.add_argument("--set", metavar="NAME=VALUE", action="append", default=[], type=set_item,
                    help="override one parameter of every run (repeat for more)")
    sg.add_argument("--no-bags", action="store_true", help="keep no bags (each run is recorded in memory and analysed)")
    sg.add_argument("--workers", type=int, default=None, help="local pool size (default: the CPUs available)")
    sg.add_argument("--no-progress", action="store_true", help="no progress bar")

    cl = command("clean", "remove what ckdrive processes killed outright left behind: their temporary folders and "
                          "Fast DDS shared-memory files no process uses (never a bag)")
    cl.add_argument("--dry-run", action="store_true", help="say what would be removed, remove nothing")

    be = command("bench", "real-time factors of the executors and their messaging floors")
    _json_arg(be, "every measurement")
    be.add_argument("--repeats", type=int, default=3,
                    help="measurements of each executor and rate, and of each messaging pattern")
    be.add_argument("--rates", default="1000,2000,4000", help="control rates in Hz, comma-separated")
    be.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    be.add_argument("--executors", default=",".join(EXECUTORS), help="executors to measure, comma-separated")
    be.add_argument("--no-progress", action="store_true", help="no progress bar")
    be.add_argument("--realtime-priorities", default="0,10", metavar="P,P",
                    help="paced runs (--pace 1, 1 kHz) with each SCHED_FIFO priority (0: ordinary scheduling); "
                         "'' for none")
    be.add_argument("--paced-only", action="store_true", help="only the paced runs")
    be.add_argument("--sections", default="executors,messaging,study",
                    help="executors (real-time factors, paced runs), messaging (what this machine's cross-process "
                         "messaging allows a step, no model) and/or study (runs per minute of the study runner)")
    be.add_argument("--messaging-steps", type=int, default=3000, help="steps of each messaging pattern run")
    be.add_argument("--study-runs", type=int, default=300, help="runs of the study section")
    be.add_argument("--study-workers", type=int, default=None, help="local pool size (default: the CPUs available)")
    return ap


def _write_json(path: str, document: dict) -> None:
    from ck_analysis.schema import versioned

    sorted_keys = json.loads(json.dumps(document, sort_keys=True))  # keys sorted at every level
    Path(path).write_text(json.dumps(versioned(sorted_keys), indent=2), encoding="utf-8")


def _cmd_run(a: argparse.Namespace) -> int:
    from ck_analysis.analyze import analyze_bag, format_summary
    from ck_drive.run_spec import MAX_STEPS, check_one_scenario, parse_set, prepare
    from ck_drive.runner import execute

    if a.json:
        check_output_file(a.json, "--json")
    options: dict[str, Any] = {"drive": a.drive, "params_file": a.params, "overrides": parse_set(a.set),
                               "scenario_file": a.scenario_file,
                               "max_steps": MAX_STEPS if a.max_steps is None else a.max_steps}
    scenario = a.scenario
    check_one_scenario(a.scenario, a.scenario_file)
    if a.from_bag:
        from ck_analysis.rerun import rerun_from_bag

        if a.params or a.scenario_file or a.scenario is not None or a.drive is not None:
            raise CkDriveError(f"--from-bag {a.from_bag!r} takes the scenario, drive and parameters from the bag; "
                               "allowed beside it: --set, --executor, --bag")
        rerun = rerun_from_bag(a.from_bag)
        scenario = None if rerun.scenario_file else rerun.scenario
        options.update(drive=rerun.drive, overrides={**rerun.overrides, **options["overrides"]},
                       scenario_file=rerun.scenario_file or None, changes=rerun.changes)
    if a.pace is not None:
        if not a.pace >= 0 or a.pace == float("inf"):
            raise ParameterError(f"--pace {a.pace!r}; allowed: {SCHEMA['lockstep.pace'].allowed()} "
                                 "(0 = as fast as possible, 1 = real time)")
        options["overrides"]["lockstep.pace"] = a.pace
    spec = prepare(scenario, executor=a.executor, bag_path=a.bag, external=a.external, launch_file=a.launch_file,
                   **options)
    taps = _foxglove_tap(a.foxglove, spec.params)
    try:
        outcome = execute(spec, show_progress=not a.no_progress, taps=taps,
                          announce=lambda line: print(line, flush=True))
    finally:
        for tap in taps:
            tap.close()
    result = analyze_bag(str(outcome.bag_path))
    result["real_time_factor"] = outcome.real_time_factor
    print(f"bag: {outcome.bag_path}")
    def factor(x: float) -> str:
        return f"{x:.2g}x" if x < 10 else f"{x:.0f}x"

    start_up = "" if not outcome.before_first_step_s else (
        f"; {factor(outcome.stepping_real_time_factor)} from step 0 on, after {outcome.before_first_step_s:.1f} s "
        "of discovery and start barrier")
    print(f"{outcome.steps} steps, {outcome.sim_s:.3f} s simulated in {outcome.wall_s:.2f} s "
          f"(real-time factor {factor(outcome.real_time_factor)}{start_up}, executor {spec.executor}, "
          f"drive {spec.params['control.drive']})")
    print(format_summary(result))
    if a.json:
        _write_json(a.json, result)
    return 0


def _cmd_analyze(a: argparse.Namespace) -> int:
    from ck_analysis.analyze import analyze_bag, format_summary, write_plots

    if a.json:
        check_output_file(a.json, "--json")
    if a.plots:
        check_output_dir(a.plots, "--plots")
    result = analyze_bag(a.bag, a.params)
    if a.plots:  # made once the bag is read, before anything is printed
        make_output_dir(a.plots, "--plots")
    print(format_summary(result))
    if a.json:
        _write_json(a.json, result)
    if a.plots:
        write_plots(a.bag, result, a.plots)
    return 0


def _cmd_play(a: argparse.Namespace) -> int:
    from ck_drive.domains import DomainLease
    from ck_drive.play import Bag, PlayOptions, play

    options = PlayOptions(rate=a.rate, topics=a.topics, loop=a.loop, clock_Hz=a.clock, delay_s=a.delay)
    options.check()
    bag = Bag(a.bag)
    bag.select(a.topics)  # a bad bag or topic is refused before the server starts
    lease = DomainLease.for_environment()  # so is a bad or busy ROS_DOMAIN_ID
    try:
        taps = _foxglove_tap(a.foxglove, bag.parameters() if a.foxglove is not None else None)
        try:
            played = play(bag, options, lease, taps, announce=lambda line: print(line, flush=True))
        finally:
            for tap in taps:
                tap.close()
    finally:
        lease.release()
    late_s = played.worst_late_ns / 1e9
    behind = f"{late_s:.3g} s" if late_s >= 1.0 else f"{late_s * 1e3:.3g} ms"
    print(f"played {played.messages} messages, the latest {behind} behind its time")
    if late_s > PLAY_BEHIND_S:
        print(f"note: playing fell up to {late_s:.3g} s behind --rate {a.rate:g}: this machine publishes these "
              "topics no faster; fewer --topics or a lower --rate keep the times")
    return 0


PLAY_BEHIND_S = 0.1
"""Lateness (s) of a played message beyond which ``play`` says the machine did not keep the rate."""


def _cmd_scenarios(a: argparse.Namespace) -> int:
    if a.from_bag is not None:
        from ck_analysis.bag import read_bag
        from ck_analysis.rerun import recorded_scenario

        if a.name is not None:
            raise CkDriveError(f"scenarios {a.name!r} with --from-bag {a.from_bag!r}; allowed: one of the two")
        print(json.dumps(recorded_scenario(read_bag(a.from_bag), a.from_bag), indent=2))
        return 0
    if a.name is not None:
        print(json.dumps(builtin_scenario(a.name), indent=2))
        return 0
    for name in SCENARIO_NAMES:
        print(f"{name:22s} {builtin_scenario(name)['summary']}")
    return 0


def _cmd_compare(a: argparse.Namespace) -> int:
    from ck_analysis.compare import compare_bags, format_comparison

    comparison = compare_bags(a.bags, a.plots)
    print(format_comparison(comparison))
    for path in comparison.get("figures", []):
        print(f"figure: {path}")
    if a.json:
        _write_json(a.json, comparison)
    return 0


def _cmd_export(a: argparse.Namespace) -> int:
    from ck_analysis.api import export

    out = Path(a.out) if a.out else Path(a.bag).with_suffix(f".{a.format}")
    path = export(a.bag, out, a.format, a.topics)
    print(f"{a.format}: {path}")
    return 0


def _cmd_design(a: argparse.Namespace) -> int:
    from ck_analysis.design.report import format_design, run_design
    from ck_contract import params
    from ck_drive.run_spec import parse_set

    if a.json:
        check_output_file(a.json, "--json")
    if a.plots:
        check_output_dir(a.plots, "--plots")
    p = params.load(a.params, parse_set(a.set))
    if a.plots:
        make_output_dir(a.plots, "--plots")
    result = run_design(p, json_path=a.json, plots_dir=a.plots)
    print(format_design(result))
    return 0


def _cmd_paper(a: argparse.Namespace) -> int:
    from ck_analysis.paper import run_paper

    run_paper(Path(a.out), executor=a.executor, jobs=a.jobs, show_progress=not a.no_progress)
    print(f"report: {Path(a.out) / 'report.md'}")
    print(f"report: {Path(a.out) / 'report.html'}")
    return 0


def _cmd_study(a: argparse.Namespace) -> int:
    from ck_analysis.study.runner import run_study
    from ck_analysis.study.spec import load_spec
    from ck_analysis.study.summary import format_summary

    result = run_study(load_spec(a.spec), Path(a.out), bags=not a.no_bags, scheduler=a.scheduler,
                       workers=a.workers, show_progress=not a.no_progress)
    print(f"{result.planned} runs planned, {result.skipped} in the table already, {result.ran} run now "
          f"({result.failed} failed) in {result.run_wall_s:.1f} s on the {result.engine}")
    print(format_summary(result.summary))
    print(f"table: {result.table_path}")
    return 0


def _cmd_strategies(a: argparse.Namespace) -> int:
    from ck_analysis.study.strategies import STRATEGIES, run_strategies, strategies_spec
    from ck_drive.run_spec import parse_set

    strategies = STRATEGIES if a.strategies is None else a.strategies
    fixed = parse_set(a.set)
    strategies_spec(a.scenarios, strategies, fixed)  # bad names and values refused before the folder exists
    check_output_dir(a.out, "--out")
    result = run_strategies(Path(a.out), a.scenarios, strategies, fixed=fixed, bags=not a.no_bags,
                            workers=a.workers, show_progress=not a.no_progress)
    study = result.study
    print(f"{study.planned} runs planned, {study.skipped} in the table already, {study.ran} run now "
          f"({study.failed} failed) in {study.run_wall_s:.1f} s")
    print(result.table_md.read_text(encoding="utf-8"), end="")
    print(f"table: {result.table_md}, {result.table_csv}; plots: {len(result.plots)} in {Path(a.out) / 'plots'}")
    return 0


BENCH_SECTIONS = ("executors", "messaging", "study")


def _cmd_bench(a: argparse.Namespace) -> int:
    from ck_analysis.study.bench import format_study_bench, study_bench
    from ck_analysis.study.runner import default_workers
    from ck_drive.bench import format_bench, run_bench
    from ck_drive.messaging import WARM_UP_STEPS, format_messaging, messaging_bench
    from ck_drive.realtime import check_priorities

    sections = a.sections.split(",")
    if not sections or any(s not in BENCH_SECTIONS for s in sections):
        raise CkDriveError(f"--sections {a.sections!r}; allowed: a comma-separated list of {', '.join(BENCH_SECTIONS)}")
    try:
        priorities = [int(p) for p in a.realtime_priorities.split(",") if p.strip()]
    except ValueError:
        raise CkDriveError(f"--realtime-priorities {a.realtime_priorities!r}; allowed: comma-separated integers "
                           "0 (ordinary scheduling) .. 99") from None
    check_priorities("--realtime-priorities", priorities)
    if "messaging" in sections and a.messaging_steps <= WARM_UP_STEPS:
        raise CkDriveError(f"--messaging-steps {a.messaging_steps}; allowed: an integer above {WARM_UP_STEPS}")
    if a.repeats < 1:
        raise CkDriveError(f"--repeats {a.repeats}; allowed: an integer >= 1")
    try:
        rates_Hz = [int(r) for r in a.rates.split(",")]
    except ValueError:
        raise CkDriveError(f"--rates {a.rates!r}; allowed: comma-separated integers (Hz)") from None
    if "study" in sections and a.study_runs < 1:
        raise CkDriveError(f"--study-runs {a.study_runs}; allowed: an integer >= 1")
    if "study" in sections and a.study_workers is not None and a.study_workers < 1:
        raise CkDriveError(f"--study-workers {a.study_workers}; allowed: an integer >= 1")
    result = {}
    if "executors" in sections:
        result = run_bench(
            rates_Hz=[] if a.paced_only else rates_Hz, repeats=a.repeats,
            duration_s=a.duration, executors=a.executors.split(","), show_progress=not a.no_progress,
            realtime_priorities=priorities,
        )
        print(format_bench(result))
    if "messaging" in sections:
        result["messaging"] = messaging_bench(a.messaging_steps, priorities, a.repeats, show_progress=not a.no_progress)
        print(format_messaging(result["messaging"]))
    if "study" in sections:
        workers = default_workers() if a.study_workers is None else a.study_workers
        result["study"] = study_bench(a.study_runs, workers, a.repeats)
        print(format_study_bench(result["study"]))
    if a.json:
        _write_json(a.json, result)
    return 0


def _cmd_clean(a: argparse.Namespace) -> int:
    from ck_drive import leftovers

    found = leftovers.find()
    verb = "would remove" if a.dry_run else "removed"
    gone = found if a.dry_run else leftovers.remove(found)
    for line in gone.lines(verb):
        print(line)
    print(leftovers.summary(gone, verb))
    kept = found.without(gone)
    for line in kept.lines("error: could not remove"):
        print(line, file=sys.stderr)
    return 1 if kept.folders or kept.fast_dds else 0


COMMANDS = {"run": _cmd_run, "analyze": _cmd_analyze, "play": _cmd_play, "scenarios": _cmd_scenarios,
            "compare": _cmd_compare, "export": _cmd_export, "design": _cmd_design, "paper": _cmd_paper,
            "study": _cmd_study, "strategies": _cmd_strategies, "bench": _cmd_bench,
            "clean": _cmd_clean}


def check_output_file(path: str, flag: str) -> None:
    """Refuse an output file whose folder is missing or not writable, or that is a folder."""
    target = Path(path)
    folder = target.parent
    if target.is_dir():
        raise CkDriveError(f"{flag} {path!r} is a folder; allowed: a file path")
    if not folder.is_dir():
        raise CkDriveError(f"{flag} {path!r}: folder {str(folder)!r} does not exist; allowed: a path in an "
                           "existing folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CkDriveError(f"{flag} {path!r}: folder {str(folder)!r} is not writable")


def check_output_dir(path: str, flag: str) -> None:
    """Refuse an output folder that is a file, or that cannot be created under its nearest
    existing ancestor."""
    target = Path(path)
    existing = next(p for p in (target, *target.parents) if p.exists())  # '.' or '/' at the latest
    if not existing.is_dir():
        what = "is a file" if existing == target else f"lies under the file {str(existing)!r}"
        raise CkDriveError(f"{flag} {path!r} {what}; allowed: a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise CkDriveError(f"{flag} {path!r}: folder {str(existing)!r} is not writable")


def make_output_dir(path: str, flag: str) -> None:
    """Create output folder ``path`` (and its parents); CkDriveError naming ``flag`` when it cannot be."""
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CkDriveError(f"{flag} {path!r}: cannot create the folder: {exc.strerror or exc}; allowed: a folder "
                           "this user may create") from None


def one_line(message: str) -> str:
    """``message`` on one line: its lines (a YAML parser's, say) joined with '; '."""
    return "; ".join(line.strip() for line in message.splitlines() if line.strip())


def _foxglove_port_given(argv: Sequence[str]) -> list[str]:
    """``argv`` with each ``--foxglove`` not followed by a port written ``--foxglove=<default port>``,
    so the optional PORT never takes the scenario or bag that follows (``run --foxglove step``)."""
    from ck_drive.foxglove_tap import DEFAULT_PORT

    out = list(argv)
    for i, arg in enumerate(out):
        if arg == "--foxglove" and (i + 1 == len(out) or not out[i + 1].lstrip("-").isdigit()):
            out[i] = f"--foxglove={DEFAULT_PORT}"
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ckdrive``; returns the exit code."""
    parser = _parser()
    args, unknown = parser.parse_known_args(_foxglove_port_given(sys.argv[1:] if argv is None else argv))
    if unknown:  # named by the command they were given to, as its other usage errors are
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    try:
        # SIGINT and SIGTERM end any command on one line (a run closes its bag first).
        with interrupts_raise():
            return COMMANDS[args.command](args)
    except CkDriveError as exc:
        print(f"error: {one_line(str(exc))}", file=sys.stderr)
        return signal_exit_code(exc) or EXIT_FAILED
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


EXIT_BROKEN_PIPE = 141
"""Exit code when the reader of stdout went away (128 + SIGPIPE, what a shell reports for it)."""


def console_main() -> None:
    """Console-script wrapper: exit with :func:`main`'s code; quietly when stdout's reader is gone
    (``ckdrive scenarios | head -1``)."""
    try:
        code = main()
        sys.stdout.flush()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        code = EXIT_BROKEN_PIPE
    sys.stderr.flush()
    # Every output is closed and every child reaped by now. The middleware's C++ singletons (shared
    # memory watchdog, participant factory) are not torn down at interpreter exit: their static
    # destructors race its own threads and may abort a process that has done all its work. What
    # multiprocessing does at exit is done first: it removes its temporary folder (the fork server
    # socket of a study's pool), which would otherwise be left in /tmp.
    if "multiprocessing.util" in sys.modules:
        sys.modules["multiprocessing.util"]._exit_function()
    os._exit(code)


if __name__ == "__main__":
    console_main()
