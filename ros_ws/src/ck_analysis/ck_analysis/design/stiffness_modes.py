"""Static stiffness chain, natural frequencies and mode shapes, tooth-mesh excitation vs modes.

Frequencies in Hz, stiffness in N/m (N/µm where the name says so). The eigen-analysis is the
undamped lumped model of :mod:`ck_plant_pkg.lumped` (motors reflected to the pitch line, one
series spring per branch, backlash closed by the preload).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ck_analysis.design.gear_strength import design_preload_N
from ck_contract.derived import derive, mesh_frequency_Hz
from ck_contract.scenarios import DESIGN_THRUST_N, RAPID_M_S
from ck_plant_pkg.lumped import branch_stiffness_N_per_m, lumped_model, natural_frequencies_Hz, static_stiffness_N_per_m

PAPER_FIRST_MODE_HZ = 120.0
MESH_HARMONICS = 5
STIFFNESS_FORMULA = "K = 2 / (1/k_red + 1/k_mesh + 1/k_rack)"


@dataclass(frozen=True)
class Mode:
    """One flexible mode: frequency and mass-normalised shape over the model's DOFs."""

    frequency_Hz: float
    shape: dict[str, float]
    description: str


@dataclass(frozen=True)
class MeshApproach:
    """Closest approach of one tooth-mesh harmonic to a flexible mode."""

    harmonic: int
    frequency_Hz: float
    nearest_mode_Hz: float
    ratio: float  # mode / harmonic


@dataclass(frozen=True)
class StiffnessReport:
    """Stiffness chain, modes and mesh excitation of one parameter set."""

    formula: str
    reducer_N_per_m: float
    mesh_mean_N_per_m: float
    rack_mount_N_per_m: float
    branch_N_per_m: float
    static_N_per_um: float
    modes: tuple[Mode, ...]
    mode_range_Hz: tuple[float, float]  # first mode over the single/double-pair mesh stiffness
    mesh_frequency_Hz: float
    mesh_table: tuple[MeshApproach, ...]
    speed_mesh_on_first_mode_m_s: float


def _describe(shape: dict[str, float]) -> str:
    motors = [v for k, v in shape.items() if k != "carriage"]
    if len(motors) == 2 and abs(shape["carriage"]) < 1e-6 * max(abs(v) for v in motors):
        return "motors in anti-phase, carriage still (preload / force-loop mode)"
    if all(np.sign(v) != np.sign(shape["carriage"]) for v in motors):
        who = "motors in phase" if len(motors) == 2 else "motor"
        return f"{who} against the carriage (drive-train mode)"
    return "mixed"


def modes(p: Mapping[str, float | int | str | bool], mesh: str = "mean") -> tuple[Mode, ...]:
    """Flexible modes (rigid-body mode dropped), ascending, with shapes normalised to max |φ| = 1."""
    model = lumped_model(p, mesh)
    freqs, shapes = natural_frequencies_Hz(model)
    out = []
    for f, phi in zip(freqs[1:], shapes.T[1:], strict=True):
        phi = phi / phi[np.argmax(np.abs(phi))]
        shape = {name: float(v) for name, v in zip(model.dof_names, phi, strict=True)}
        out.append(Mode(float(f), shape, _describe(shape)))
    return tuple(out)


def mesh_table(mesh_Hz: float, mode_Hz: tuple[float, ...], harmonics: int = MESH_HARMONICS) -> tuple[MeshApproach, ...]:
    """For each harmonic n f_m (n = 1..harmonics) the nearest flexible mode and mode / harmonic."""
    rows = []
    for n in range(1, harmonics + 1):
        f = n * mesh_Hz
        nearest = min(mode_Hz, key=lambda fm, f=f: abs(fm - f))
        rows.append(MeshApproach(n, f, nearest, nearest / f))
    return tuple(rows)


def stiffness_report(p: Mapping[str, float | int | str | bool]) -> StiffnessReport:
    """Static stiffness, modes and the mesh-frequency table at the rapid traverse speed."""
    d = derive(p)
    flexible = modes(p)
    first = [modes(p, mesh)[0].frequency_Hz for mesh in ("single", "double")]
    f_mesh = mesh_frequency_Hz(RAPID_M_S, float(p["gear.module_m"]))
    return StiffnessReport(
        formula=STIFFNESS_FORMULA if p["control.drive"] == "dual" else "K = 1 / (1/k_red + 1/k_mesh + 1/k_rack)",
        reducer_N_per_m=d.reducer_stiffness_N_per_m,
        mesh_mean_N_per_m=d.mean_mesh_stiffness_N_per_m,
        rack_mount_N_per_m=float(p["rack.mount_stiffness_N_per_m"]),
        branch_N_per_m=branch_stiffness_N_per_m(p),
        static_N_per_um=static_stiffness_N_per_m(p) / 1e6,
        modes=flexible,
        mode_range_Hz=(min(first), max(first)),
        mesh_frequency_Hz=f_mesh,
        mesh_table=mesh_table(f_mesh, tuple(m.frequency_Hz for m in flexible)),
        speed_mesh_on_first_mode_m_s=flexible[0].frequency_Hz * d.pitch_m,
    )


def paper_mode_comparison(p: Mapping[str, float | int | str | bool]) -> str:
    """One paragraph: our first mode against the paper's 120 Hz, and what sets the difference."""
    d = derive(p)
    f1 = modes(p)[0].frequency_Hz
    rigid_rack = modes({**p, "rack.mount_stiffness_N_per_m": 1e13})[0].frequency_Hz
    ratio40 = modes({**p, "reducer.ratio": 40.0})[0].frequency_Hz
    worst_N = DESIGN_THRUST_N + design_preload_N(p)
    torque40_Nm = worst_N * d.pitch_radius_m / (40.0 * float(p["reducer.efficiency"]))
    return (
        f"first flexible mode {f1:.1f} Hz vs the paper's {PAPER_FIRST_MODE_HZ:.0f} Hz "
        f"({100.0 * (f1 / PAPER_FIRST_MODE_HZ - 1.0):+.0f} %). The paper gives no mass or stiffness data; "
        f"here the mode is computed from the chosen parts: reflected motor mass J i²/r² = "
        f"{d.motor_mass_kg:.0f} kg per motor at i = {float(p['reducer.ratio']):g}, branch spring "
        f"{d.branch_mean_stiffness_N_per_m / 1e6:.0f} N/µm (reducer {d.reducer_stiffness_N_per_m / 1e6:.0f}, "
        f"mean mesh {d.mean_mesh_stiffness_N_per_m / 1e6:.0f}, rack mount "
        f"{float(p['rack.mount_stiffness_N_per_m']) / 1e6:.0f} N/µm in series). A rigid rack mount would give "
        f"{rigid_rack:.1f} Hz and i = 40 {ratio40:.1f} Hz, but at i = 40 one motor would need {torque40_Nm:.0f} Nm "
        f"to carry the {DESIGN_THRUST_N / 1e3:.0f} kN thrust plus preload "
        f"(limit {float(p['motor.torque_limit_Nm']):.0f} Nm). "
        f"REF §2 consistency warning: 120 Hz needs a low reflected inertia and a very stiff reducer."
    )
