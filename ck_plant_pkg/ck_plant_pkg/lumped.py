"""Linear lumped-mass model of the drive chain: mass and stiffness matrices, static stiffness.

Translational coordinates at the pitch line: motor ``j`` contributes the reflected mass
``J i² / r²`` at coordinate ``r θ_j / i``; the carriage has mass ``M``. Each branch is the
series spring reducer + mesh + rack mount (``ck_contract.derived``), linearised with the mesh at
the stiffness chosen by ``mesh`` ("mean", "single" or "double" pair) and the backlash closed
(preload on). Used by the physics tests and by the design check.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ck_contract.derived import derive, series


@dataclass(frozen=True)
class LumpedModel:
    """``M q̈ + C q̇ + K q = B f`` in pitch-line coordinates (m, kg, N/m, Ns/m)."""

    dof_names: tuple[str, ...]
    mass_kg: np.ndarray
    damping_Ns_per_m: np.ndarray
    stiffness_N_per_m: np.ndarray
    branch_stiffness_N_per_m: float


def branch_stiffness_N_per_m(p: Mapping[str, float | int | str | bool], mesh: str = "mean") -> float:
    """Series stiffness of one branch (reducer, mesh, rack mount) at the pitch line, N/m."""
    d = derive(p)
    k_mesh = {
        "mean": d.mean_mesh_stiffness_N_per_m,
        "single": d.single_pair_stiffness_N_per_m,
        "double": d.double_pair_stiffness_N_per_m,
    }[mesh]
    return series(d.reducer_stiffness_N_per_m, k_mesh, float(p["rack.mount_stiffness_N_per_m"]))


def lumped_model(p: Mapping[str, float | int | str | bool], mesh: str = "mean") -> LumpedModel:
    """Mass, damping and stiffness matrices of the motors + carriage chain.

    Dual drive: DOFs (master motor, slave motor, carriage); single drive: (master motor, carriage).
    """
    d = derive(p)
    k = branch_stiffness_N_per_m(p, mesh)
    c = d.branch_damping_Ns_per_m
    m_mot = d.motor_mass_kg
    m_car = float(p["carriage.mass_kg"])
    if p["control.drive"] == "dual":
        names: tuple[str, ...] = ("master_motor", "slave_motor", "carriage")
        masses = [m_mot, m_mot, m_car]
        pattern = np.array([[1.0, 0.0, -1.0], [0.0, 1.0, -1.0], [-1.0, -1.0, 2.0]])
    else:
        names = ("master_motor", "carriage")
        masses = [m_mot, m_car]
        pattern = np.array([[1.0, -1.0], [-1.0, 1.0]])
    return LumpedModel(names, np.diag(masses), c * pattern, k * pattern, k)


def natural_frequencies_Hz(model: LumpedModel) -> tuple[np.ndarray, np.ndarray]:
    """Undamped natural frequencies (ascending, Hz; the rigid-body mode is 0) and mode shapes.

    Mode shapes are columns, mass-normalised (φᵀ M φ = 1).
    """
    m_inv_sqrt = np.diag(1.0 / np.sqrt(np.diag(model.mass_kg)))
    a = m_inv_sqrt @ model.stiffness_N_per_m @ m_inv_sqrt
    w2, v = np.linalg.eigh(a)
    w2 = np.clip(w2, 0.0, None)
    return np.sqrt(w2) / (2.0 * np.pi), m_inv_sqrt @ v


def static_stiffness_N_per_m(p: Mapping[str, float | int | str | bool], mesh: str = "mean") -> float:
    """Static stiffness of the drive at the carriage with the motors held: branches in parallel.

    K = n_branches / (1/k_red + 1/k_mesh + 1/k_rack), the paper's series/parallel chain.
    """
    n = 2 if p["control.drive"] == "dual" else 1
    return n * branch_stiffness_N_per_m(p, mesh)
