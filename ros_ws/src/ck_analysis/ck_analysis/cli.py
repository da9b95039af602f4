"""``ckdrive``: run scenarios, analyse bags, check the design, reproduce the paper, benchmark.

Every error a user can cause is reported on one line (``error: ...``) with a non-zero exit;
no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from ck_contract.errors import CkDriveError
from ck_contract.scenarios import DEFAULT_SCENARIO, SCENARIO_NAMES, builtin_scenario

EXIT_FAILED = 1
EXIT_USAGE = 2


def _add_param_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", metavar="FILE", help="ROS 2 parameter YAML over the CK61250 defaults")
    p.add_argument("--set", metavar="NAME=VALUE", action="append", default=[], help="override one parameter")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ckdrive", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario and record it to one MCAP")
    run.add_argument("scenario", nargs="?", default=DEFAULT_SCENARIO, help=f"one of: {', '.join(SCENARIO_NAMES)}")
    run.add_argument("--executor", default="direct", help="direct | composed | processes")
    run.add_argument("--drive", default="dual", help="dual (master + slave preload) | single (baseline)")
    run.add_argument("--scenario-file", default="", metavar="JSON", help="a scenario of your own")
    run.add_argument("--bag", metavar="PATH", help="bag path (default bags/<scenario>_<drive>_<executor>_<time>.mcap)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--json", metavar="FILE", help="also write the summary as JSON")
    _add_param_args(run)

    an = sub.add_parser("analyze", help="metrics of a recorded run, from the bag alone")
    an.add_argument("bag")
    an.add_argument("--json", metavar="FILE")
    an.add_argument("--plots", metavar="DIR")

    sub.add_parser("scenarios", help="list the built-in scenarios")

    de = sub.add_parser("design", help="gear strength, stiffness, modes, loop margins, tuners")
    de.add_argument("--json", metavar="FILE")
    de.add_argument("--plots", metavar="DIR")
    _add_param_args(de)

    pa = sub.add_parser("paper", help="run every scenario for both drives and write the report")
    pa.add_argument("--out", default="out/paper", metavar="DIR")
    pa.add_argument("--executor", default="direct")
    pa.add_argument("--jobs", type=int, default=2)
    pa.add_argument("--no-progress", action="store_true")

    st = sub.add_parser("study", help="grid or Monte Carlo study: one results-table row per run, summary plots")
    st.add_argument("spec", metavar="SPEC.yaml", help="the study spec (docs/studies.md)")
    st.add_argument("--out", default="out/study", metavar="DIR", help="results.parquet, bags/, plots/, summary.json")
    st.add_argument("--no-bags", action="store_true", help="keep no bags (each run is recorded in memory and analysed)")
    st.add_argument("--scheduler", metavar="tcp://HOST:8786", help="run on this Dask scheduler's workers")
    st.add_argument("--workers", type=int, default=None, help="local pool size (default: the CPUs available)")
    st.add_argument("--no-progress", action="store_true")

    be = sub.add_parser("bench", help="real-time factors of the executors and their messaging floors")
    be.add_argument("--json", metavar="FILE")
    be.add_argument("--repeats", type=int, default=3)
    be.add_argument("--rates", default="1000,2000,4000", help="control rates in Hz")
    be.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    be.add_argument("--executors", default="direct,composed,processes")
    be.add_argument("--sections", default="executors,study", help="executors (real-time factors) and/or study "
                    "(runs per minute of the study runner)")
    be.add_argument("--study-runs", type=int, default=300, help="runs of the study section")
    be.add_argument("--study-workers", type=int, default=None, help="local pool size (default: the CPUs available)")
    return ap


def _cmd_run(a: argparse.Namespace) -> int:
    from ck_analysis.analyze import analyze_bag, format_summary
    from ck_drive.run_spec import parse_set, prepare
    from ck_drive.runner import execute

    spec = prepare(a.scenario, drive=a.drive, executor=a.executor, params_file=a.params,
                   overrides=parse_set(a.set), scenario_file=a.scenario_file, bag_path=a.bag)
    outcome = execute(spec, show_progress=not a.no_progress)
    result = analyze_bag(str(outcome.bag_path))
    result["real_time_factor"] = outcome.real_time_factor
    print(f"bag: {outcome.bag_path}")
    print(f"{outcome.steps} steps, {outcome.sim_s:.3f} s simulated in {outcome.wall_s:.2f} s "
          f"(real-time factor {outcome.real_time_factor:.1f}x, executor {spec.executor}, drive {a.drive})")
    print(format_summary(result))
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=2, sort_keys=True), encoding="utf-8")
    return 0


def _cmd_analyze(a: argparse.Namespace) -> int:
    from ck_analysis.analyze import analyze_bag, format_summary, write_plots

    result = analyze_bag(a.bag)
    print(format_summary(result))
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=2, sort_keys=True), encoding="utf-8")
    if a.plots:
        Path(a.plots).mkdir(parents=True, exist_ok=True)
        write_plots(a.bag, result, a.plots)
    return 0


def _cmd_scenarios(_a: argparse.Namespace) -> int:
    for name in SCENARIO_NAMES:
        print(f"{name:22s} {builtin_scenario(name)['summary']}")
    return 0


def _cmd_design(a: argparse.Namespace) -> int:
    from ck_analysis.design.report import format_design, run_design
    from ck_contract import params
    from ck_drive.run_spec import parse_set

    p = params.load(a.params, parse_set(a.set))
    if a.plots:
        Path(a.plots).mkdir(parents=True, exist_ok=True)
    result = run_design(p, json_path=a.json, plots_dir=a.plots)
    print(format_design(result))
    return 0


def _cmd_paper(a: argparse.Namespace) -> int:
    from ck_analysis.paper import run_paper

    run_paper(Path(a.out), executor=a.executor, jobs=a.jobs, show_progress=not a.no_progress)
    print(f"report: {Path(a.out) / 'report.md'}")
    return 0


def _cmd_study(a: argparse.Namespace) -> int:
    from ck_analysis.study.runner import run_study
    from ck_analysis.study.spec import load_spec
    from ck_analysis.study.summary import format_summary

    result = run_study(load_spec(a.spec), Path(a.out), bags=not a.no_bags, scheduler=a.scheduler,
                       workers=a.workers, show_progress=not a.no_progress)
    print(f"{result.planned} runs planned, {result.skipped} in the table already, {result.ran} run now "
          f"({result.failed} failed) in {result.run_wall_s:.1f} s")
    print(format_summary(result.summary))
    print(f"table: {result.table_path}")
    return 0


BENCH_SECTIONS = ("executors", "study")


def _cmd_bench(a: argparse.Namespace) -> int:
    from ck_analysis.study.bench import format_study_bench, study_bench
    from ck_analysis.study.runner import default_workers
    from ck_drive.bench import format_bench, run_bench

    sections = a.sections.split(",")
    if not sections or any(s not in BENCH_SECTIONS for s in sections):
        raise CkDriveError(f"--sections {a.sections!r}; allowed: a comma-separated list of {', '.join(BENCH_SECTIONS)}")
    result = {}
    if "executors" in sections:
        result = run_bench(
            rates_Hz=[int(r) for r in a.rates.split(",")], repeats=a.repeats, duration_s=a.duration,
            executors=a.executors.split(","),
        )
        print(format_bench(result))
    if "study" in sections:
        workers = default_workers() if a.study_workers is None else a.study_workers
        result["study"] = study_bench(a.study_runs, workers, a.repeats)
        print(format_study_bench(result["study"]))
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=2, sort_keys=True), encoding="utf-8")
    return 0


COMMANDS = {"run": _cmd_run, "analyze": _cmd_analyze, "scenarios": _cmd_scenarios, "design": _cmd_design,
            "paper": _cmd_paper, "study": _cmd_study, "bench": _cmd_bench}


def one_line(message: str) -> str:
    """``message`` on one line: its lines (a YAML parser's, say) joined with '; '."""
    return "; ".join(line.strip() for line in message.splitlines() if line.strip())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ckdrive``; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except CkDriveError as exc:
        print(f"error: {one_line(str(exc))}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


def console_main() -> None:
    """Console-script wrapper: exit with :func:`main`'s code."""
    raise SystemExit(main())


if __name__ == "__main__":
    console_main()
