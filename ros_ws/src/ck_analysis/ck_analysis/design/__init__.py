"""Design verification and frequency-domain tuning of the CK61250 drive.

Modules, one concept each: :mod:`gear_strength` (Lewis, ISO 6336), :mod:`stiffness_modes`
(stiffness chain, modes, mesh excitation), :mod:`plant_model` and :mod:`control_laws` (linear
blocks), :mod:`loops` (closed loops and loop breaks), :mod:`margins`, :mod:`disturbance`,
:mod:`tuning` (the gain tuner), :mod:`identify` (nonlinear-plant cross-check), :mod:`plots` and
:mod:`report` (:func:`~ck_analysis.design.report.run_design`, ``format_design``).
"""
