"""Bode plots of the design check (PNG, matplotlib Agg backend): every loop break, disturbance, identification."""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ck_analysis.design.disturbance import UM_PER_KN, compliance_m_per_N
from ck_analysis.design.identify import Identification
from ck_analysis.design.loops import loop_transfer
from ck_analysis.design.margins import Margins, gain_crossings_Hz, grid_Hz, phase_margin_deg, response
from ck_analysis.png import save_figure

Params = Mapping[str, float | int | str | bool]
LOOP_TITLES = {
    "torque": "Master torque command into the drive (every loop closed)",
    "position": "Master position loop (speed PI, slave force loop, DOB closed)",
    "scale": "Linear scale into every law that reads it (master, DOB)",
    "speed": "Master speed PI loop (position loop open)",
    "force": "Slave force loop (master loops and DOB closed)",
    "dob": "DOB estimate into the master law",
    "sync": "Slave speed coupling (slave motor speed into the slave law)",
    "baseline": "Baseline single-motor PID loop",
}
"""Title of the Bode plot of each loop break (:data:`ck_analysis.design.loops.LOOP_BREAKS`)."""


def _bode_axes(title: str) -> tuple[Figure, tuple[Axes, Axes]]:
    fig = Figure(figsize=(8, 6))
    mag, ph = fig.subplots(2, 1, sharex=True)
    fig.suptitle(title)
    mag.set_ylabel("|L| (dB)")
    ph.set_ylabel("∠L (deg)")
    ph.set_xlabel("frequency (Hz)")
    for ax in (mag, ph):
        ax.grid(True, which="both", alpha=0.3)
    return fig, (mag, ph)


def loop_bode(p: Params, loop: str, margins: Margins, path: Path) -> None:
    """Bode plot of one loop transfer function with its crossover and margins marked."""
    sys = loop_transfer(p, loop)
    f = grid_Hz(sys)
    values = response(sys, f)
    fig, (mag, ph) = _bode_axes(LOOP_TITLES[loop])
    phase_deg = np.degrees(np.unwrap(np.angle(values)))
    # whole turns off, so the phase reads against -180° at the crossover (or, without one, at the -180° crossing)
    if np.isfinite(margins.crossover_Hz):
        phase_deg -= 360.0 * np.ceil(np.interp(margins.crossover_Hz, f, phase_deg) / 360.0)
    elif np.isfinite(margins.phase_crossover_Hz):
        phase_deg -= 360.0 * np.round((np.interp(margins.phase_crossover_Hz, f, phase_deg) + 180.0) / 360.0)
    mag.semilogx(f, 20 * np.log10(np.abs(values)))
    ph.semilogx(f, phase_deg)
    mag.axhline(0.0, color="k", lw=0.8)
    ph.axhline(-180.0, color="k", lw=0.8)
    if not np.isfinite(margins.crossover_Hz):
        mag.plot([], [], " ", label="no 0 dB crossing: no phase margin")
    # The margin is read at one gain crossover (the smallest |PM|); the others are marked too.
    others = [(fc, float(phase_margin_deg(np.degrees(np.angle(response(sys, np.array([fc]))[0])))))
              for fc in gain_crossings_Hz(sys) if not math.isclose(fc, margins.crossover_Hz, rel_tol=1e-6)]
    for ax in (mag, ph):
        if np.isfinite(margins.crossover_Hz):
            ax.axvline(margins.crossover_Hz, color="tab:green", ls="--",
                       label=f"crossover {margins.crossover_Hz:.1f} Hz, PM {margins.phase_margin_deg:.1f}°")
        for fc, pm in others:
            distance = 2 * math.sin(math.radians(abs(pm)) / 2)  # |1 + L| where |L| = 1
            ax.axvline(fc, color="tab:gray", ls="--", lw=0.8,
                       label=f"also 0 dB at {fc:.1f} Hz, PM {pm:.1f}° (|1+L| = {distance:.2f})")
        if np.isfinite(margins.phase_crossover_Hz):
            ax.axvline(margins.phase_crossover_Hz, color="tab:red", ls=":",
                       label=f"-180° at {margins.phase_crossover_Hz:.1f} Hz, GM {margins.gain_margin_dB:.1f} dB")
    mag.legend(loc="lower left", fontsize=8, title="PM = 180° + ∠L, wrapped to ±180°" if others else None,
               title_fontsize=8)
    save_figure(fig, path)


def disturbance_bode(p: Params, path: Path) -> None:
    """Compliance |x / F| of a carriage force with and without the DOB compensation."""
    f = np.geomspace(0.1, 0.4999 / float(p["control.period_s"]), 800)
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for dob, label in ((False, "without DOB compensation"), (True, "with DOB compensation")):
        ax.loglog(f, np.abs(compliance_m_per_N(p, f, dob)) * UM_PER_KN, label=label)
    ax.set_title("Carriage force to position error")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("|e / F| (µm/kN)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save_figure(fig, path)


def identification_bode(ident: Identification, path: Path) -> None:
    """:func:`identification_figure` written as PNG at ``path``."""
    save_figure(identification_figure(ident), path)


def identification_figure(ident: Identification) -> Figure:
    """Identified scale-loop lines over the linear model's response at the same lines; the phase
    unwrapped as the loop Bode draws it, the identified lines on the model's turn (the model's
    unwrapped phase plus the lines' own difference to it, within ±180°)."""
    fig, (mag, ph) = _bode_axes("Scale loop at the excited lines: nonlinear plant vs linear model")
    model_deg = np.degrees(np.unwrap(np.angle(ident.model)))
    measured_deg = model_deg + np.degrees(np.angle(ident.measured / ident.model))
    for values, phase_deg, style, label in ((ident.model, model_deg, "x", "linear model"),
                                            (ident.measured, measured_deg, "o", "identified")):
        mag.semilogx(ident.freqs_Hz, 20 * np.log10(np.abs(values)), style, ms=3, label=label)
        ph.semilogx(ident.freqs_Hz, phase_deg, style, ms=3)
    mag.axhline(0.0, color="k", lw=0.8)
    ph.axhline(-180.0, color="k", lw=0.8)
    mag.legend(fontsize=8)
    return fig
