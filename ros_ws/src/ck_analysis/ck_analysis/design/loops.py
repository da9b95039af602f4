"""Closed-loop linear models of the drive: the sampled plant wired to the control-law blocks.

Discrete time at ``control.period_s``: the plant is sampled exactly with its torque commands held
(ZOH), each law computes at ``t_k`` from the samples at ``t_k`` (no extra computation delay; the
DOB estimate reaches the master one step late, as scheduled). Loop transfer functions are taken
by breaking one feedback signal at one consumer with every other loop closed:

- ``torque``: the master's torque command into the drive (the plant), every loop closed: the
  break at the actuator, where a frequency-response measurement of the drive injects;
- ``position``: scale position ``x`` into the master law's position controller, with the speed
  PI, the slave force loop and the DOB (also reading the scale when scale-fed) closed: the outer
  loop of the cascade, the one tuned for the phase-margin target;
- ``scale``: the linear scale ``x`` into every law that reads it (master law and a scale-fed DOB):
  the loop an injection into the scale signal measures (:mod:`ck_analysis.design.identify`);
- ``speed``: master motor speed ``w_m`` into the master law's speed PI, position loop open
  (``Kp = 0``, the inner loop of the cascade on its own);
- ``force``: slave mesh force ``F_s`` into the slave law (master loops and DOB closed);
- ``dob``: the estimate ``d_hat`` into the master law (the observer's compensation loop);
- ``sync``: slave motor speed ``w_s`` into the slave law's speed coupling;
- ``baseline``: scale position ``x`` into the single-motor PID (``control.drive = single_pid``).

With ``control.drive = single`` the ``position``, ``speed`` and ``torque`` breaks are those of the
one-motor cascade; its position controller reads the dual position feedback ``x_fb``
(:func:`~ck_analysis.design.control_laws.dual_feedback`), so its ``position`` break cuts ``x_fb``
and its ``scale`` break cuts ``x`` into that feedback.

``L = -y / u`` with ``u`` injected at the consumer and ``y`` the plant's signal, so the loop is
stable with margins read on ``L`` as for a negative-feedback loop.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import control

from ck_analysis.design.control_laws import baseline_law, disturbance_observer, dual_feedback, master_law, slave_law
from ck_analysis.design.plant_model import sampled_plant
from ck_master_ctrl_pkg.master_law import single_cascade_params
from ck_plant_pkg.setpoint_filter import SetpointFilter

Params = Mapping[str, float | int | str | bool]

LOOP_BREAKS: dict[str, tuple[str, tuple[str, ...]]] = {
    "torque": ("tau_m_cmd", ("plant_d", "setpoint_filter")),  # the drive's input: its filter's when set
    "position": ("x", ("master",)),
    "scale": ("x", ("master", "dob", "dual_feedback")),
    "speed": ("w_m", ("master",)),
    "force": ("F_s", ("slave",)),
    "dob": ("d_hat", ("master",)),
    "sync": ("w_s", ("slave",)),
    "baseline": ("x", ("baseline",)),
}


def _rename_input(sys: control.StateSpace, old: str, new: str) -> control.StateSpace:
    labels = [new if name == old else name for name in sys.input_labels]
    return control.ss(sys.A, sys.B, sys.C, sys.D, sys.dt, inputs=labels, outputs=sys.output_labels, name=sys.name)


def drive_blocks(p: Params, feed_sign: int = 0) -> list[control.StateSpace]:
    """Plant and control-law blocks of the drive in ``control.drive`` mode (single: the master's cascade
    with the one-motor gains, no observer; single_pid: the paper's baseline PID)."""
    plant = sampled_plant(p, feed_sign)
    drive = [plant]
    setpoint_filter = SetpointFilter.from_params(p)
    if setpoint_filter is not None:  # in the drive: the laws (and the DOB) read the command before it
        b0, b1, b2, a1, a2 = setpoint_filter.coefficients
        filter_ss = control.ss(control.tf([b0, b1, b2], [1.0, a1, a2], float(p["control.period_s"])))
        drive = [_rename_input(plant, "tau_m_cmd", "tau_m_filtered"),
                 control.ss(filter_ss.A, filter_ss.B, filter_ss.C, filter_ss.D, filter_ss.dt, inputs=["tau_m_cmd"],
                            outputs=["tau_m_filtered"], name="setpoint_filter")]
    if p["control.drive"] == "single_pid":
        return [*drive, baseline_law(p)]
    if p["control.drive"] == "single":
        return [*drive, _rename_input(master_law(single_cascade_params(p)), "x", "x_fb"), dual_feedback(p)]
    return [*drive, master_law(p), slave_law(p), disturbance_observer(p)]


def closed_loop(p: Params, inputs: Sequence[str], outputs: Sequence[str], feed_sign: int = 0,
                open_at: str | None = None) -> control.StateSpace:
    """Interconnected drive from ``inputs`` to ``outputs``; ``open_at`` names a loop of
    :data:`LOOP_BREAKS` to cut (its consumers then read the external input ``<signal>_loop``)."""
    blocks = drive_blocks(p, feed_sign)
    if open_at is not None:
        signal, consumers = loop_break(p, open_at)
        blocks = [_rename_input(b, signal, f"{signal}_loop") if b.name in consumers else b for b in blocks]
    return control.interconnect(blocks, inplist=list(inputs), outlist=list(outputs), name="drive",
                                check_unused=False)


def loop_break(p: Params, loop: str) -> tuple[str, tuple[str, ...]]:
    """Signal and consumers of ``loop`` in ``p``'s drive: :data:`LOOP_BREAKS`, but the one-motor
    cascade's ``position`` break cuts its dual position feedback ``x_fb``."""
    if loop == "position" and p["control.drive"] == "single":
        return "x_fb", ("master",)
    return LOOP_BREAKS[loop]


def loop_transfer(p: Params, loop: str, feed_sign: int = 0) -> control.StateSpace:
    """Loop transfer function ``L`` (SISO, discrete) of one of :data:`LOOP_BREAKS`."""
    signal, _ = loop_break(p, loop)
    if loop == "speed":
        p = {**p, "master.position_gain_per_s": 0.0, "single.position_gain_per_s": 0.0}
    return -closed_loop(p, [f"{signal}_loop"], [signal], feed_sign, open_at=loop)


def spectral_radius(p: Params, feed_sign: int = 0) -> float:
    """Largest closed-loop pole magnitude |z| of the whole drive (< 1: every loop stable)."""
    sys = closed_loop(p, ["f_dist"], ["x"], feed_sign)
    return float(max(abs(sys.poles())))
