"""``ckdrive``: run scenarios, analyse bags, check the design, reproduce the paper, benchmark.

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

from ck_contract.errors import CkDriveError
from ck_contract.scenarios import DEFAULT_SCENARIO, SCENARIO_NAMES, builtin_scenario
from ck_drive.interrupts import interrupts_raise

EXIT_FAILED = 1
EXIT_USAGE = 2


def _add_param_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--params", metavar="FILE", help="ROS 2 parameter YAML over the CK61250 defaults")
    p.add_argument("--set", metavar="NAME=VALUE", action="append", default=[], help="override one parameter")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ckdrive", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run a scenario and record it to one MCAP")
    run.add_argument("scenario", nargs="?", default=None,
                     help=f"one of: {', '.join(SCENARIO_NAMES)} (default {DEFAULT_SCENARIO})")
    run.add_argument("--executor", default="direct", help="direct | composed | processes")
    run.add_argument("--drive", default=None, help="dual (master + slave preload, the default) | single (baseline)")
    run.add_argument("--scenario-file", default=None, metavar="JSON", help="a scenario of your own")
    run.add_argument("--max-steps", type=int, default=None, metavar="N",
                     help="allow a run of up to N steps (default: refuse more than 1000000)")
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

    be = sub.add_parser("bench", help="real-time factors of the executors and their messaging floors")
    be.add_argument("--json", metavar="FILE")
    be.add_argument("--repeats", type=int, default=3)
    be.add_argument("--rates", default="1000,2000,4000", help="control rates in Hz")
    be.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run")
    be.add_argument("--executors", default="direct,composed,processes")
    return ap


def _cmd_run(a: argparse.Namespace) -> int:
    from ck_analysis.analyze import analyze_bag, format_summary
    from ck_drive.run_spec import MAX_STEPS, parse_set, prepare
    from ck_drive.runner import execute

    if a.json:
        check_output_file(a.json, "--json")
    spec = prepare(a.scenario, drive=a.drive, executor=a.executor, params_file=a.params,
                   overrides=parse_set(a.set), scenario_file=a.scenario_file, bag_path=a.bag,
                   max_steps=MAX_STEPS if a.max_steps is None else a.max_steps)
    outcome = execute(spec, show_progress=not a.no_progress, announce=lambda line: print(line, flush=True))
    result = analyze_bag(str(outcome.bag_path))
    result["real_time_factor"] = outcome.real_time_factor
    print(f"bag: {outcome.bag_path}")
    drive = spec.params["control.drive"]
    print(f"{outcome.steps} steps, {outcome.sim_s:.3f} s simulated in {outcome.wall_s:.2f} s "
          f"(real-time factor {outcome.real_time_factor:.1f}x, executor {spec.executor}, drive {drive})")
    print(format_summary(result))
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=2, sort_keys=True), encoding="utf-8")
    return 0


def _cmd_analyze(a: argparse.Namespace) -> int:
    from ck_analysis.analyze import analyze_bag, format_summary, write_plots

    if a.json:
        check_output_file(a.json, "--json")
    if a.plots:
        check_output_dir(a.plots, "--plots")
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


def _cmd_bench(a: argparse.Namespace) -> int:
    from ck_drive.bench import format_bench, run_bench

    result = run_bench(
        rates_Hz=[int(r) for r in a.rates.split(",")], repeats=a.repeats, duration_s=a.duration,
        executors=a.executors.split(","),
    )
    print(format_bench(result))
    if a.json:
        Path(a.json).write_text(json.dumps(result, indent=2, sort_keys=True), encoding="utf-8")
    return 0


COMMANDS = {"run": _cmd_run, "analyze": _cmd_analyze, "scenarios": _cmd_scenarios, "design": _cmd_design,
            "paper": _cmd_paper, "bench": _cmd_bench}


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


def one_line(message: str) -> str:
    """``message`` on one line: its lines (a YAML parser's, say) joined with '; '."""
    return "; ".join(line.strip() for line in message.splitlines() if line.strip())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ckdrive``; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        # SIGINT and SIGTERM end any command on one line (a run closes its bag first).
        with interrupts_raise():
            return COMMANDS[args.command](args)
    except CkDriveError as exc:
        print(f"error: {one_line(str(exc))}", file=sys.stderr)
        return EXIT_FAILED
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
    # destructors race its own threads and may abort a process that has done all its work.
    os._exit(code)


if __name__ == "__main__":
    console_main()
