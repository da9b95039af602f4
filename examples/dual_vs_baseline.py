"""The dual drive against the single-motor baseline on one scenario, from recorded bags.

Runs the built-in ``step`` scenario (0.5 s) on both drives with the ``direct`` executor, keeps
both bags, compares them with ``ckdrive.compare`` (every metric side by side, the error, force
and preload traces overlaid) and exports the dual drive's bag as a CSV table.

    .venv/bin/python examples/dual_vs_baseline.py --out out/examples --scenario step
"""

from __future__ import annotations

import argparse
from pathlib import Path

import ckdrive


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/examples", help="output folder (default: out/examples)")
    ap.add_argument("--scenario", default="step", help="built-in scenario (default: step)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    bags = []
    for drive in ("dual", "single"):
        bag = out / f"{args.scenario}_{drive}.mcap"
        bag.unlink(missing_ok=True)  # a bag is never overwritten: remove the one of an earlier run
        result = ckdrive.run(args.scenario, drive=drive, bag=bag, check=True)
        max_um = result.analysis.metric("tracking.max_abs_error_um")
        print(f"{drive:6s}: {result.steps} steps, max error {max_um:.2f} µm")
        bags.append(bag)

    comparison = ckdrive.compare(bags, plots_dir=out / "dual_vs_baseline")
    print(ckdrive.format_comparison(comparison))
    table = ckdrive.export(bags[0], out / f"{args.scenario}_dual.csv", "csv")
    print(f"figures: {', '.join(comparison['figures'])}")
    print(f"table: {table}")


if __name__ == "__main__":
    main()
