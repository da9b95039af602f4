"""Sweep the master's position-loop gain on the step scenario and plot what it does.

Each run is the built-in ``step`` scenario (0.1 mm at 0.1 s through the interpolator, 0.6 s
simulated) on the dual drive, ``direct`` executor, with ``master.position_gain_per_s`` set by an
override; no bag is kept.
Writes ``gain_sweep.png`` (overshoot and peak following error against the gain) and
``gain_sweep.csv`` (one row per gain) into the output folder.

    .venv/bin/python examples/gain_sweep.py --out out/examples
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from matplotlib.figure import Figure

import ckdrive

GAINS_PER_S = (40.0, 66.9, 100.0, 130.0)
"""Position-loop gains Kp (1/s); 66.9 is the CK61250 default (docs/parameters.md)."""
METRICS = ("tracking.overshoot_pct", "tracking.servo_max_abs_error_um", "tracking.steady_state_error_um")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/examples", help="output folder (default: out/examples)")
    out = Path(ap.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)

    rows = []
    for gain in GAINS_PER_S:
        result = ckdrive.run("step", overrides={"master.position_gain_per_s": gain})
        if not result.complete:
            raise SystemExit(f"error: the run with Kp = {gain} 1/s stopped: {result.reason}")
        row = {"position_gain_per_s": gain, **{name: result.analysis.metric(name) for name in METRICS}}
        rows.append(row)
        print(f"Kp {gain:6.1f} 1/s: overshoot {row['tracking.overshoot_pct']:6.2f} %, peak following error "
              f"{row['tracking.servo_max_abs_error_um']:6.2f} µm, "
              f"steady-state error {row['tracking.steady_state_error_um']:5.2f} µm")

    with open(out / "gain_sweep.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)

    fig = Figure(figsize=(8, 4), layout="constrained")
    left = fig.add_subplot()
    gains = [r["position_gain_per_s"] for r in rows]
    left.plot(gains, [r["tracking.overshoot_pct"] for r in rows], "o-", color="C0")
    left.set(xlabel="position-loop gain Kp (1/s)", title="0.1 mm step against the position-loop gain")
    left.set_ylabel("overshoot (%), circles", color="C0")
    right = left.twinx()
    right.plot(gains, [r["tracking.servo_max_abs_error_um"] for r in rows], "s--", color="C1")
    right.set_ylabel("peak following error, scale (µm), squares", color="C1")
    fig.savefig(out / "gain_sweep.png", dpi=100)
    print(f"wrote {out / 'gain_sweep.png'} and {out / 'gain_sweep.csv'}")


if __name__ == "__main__":
    main()
