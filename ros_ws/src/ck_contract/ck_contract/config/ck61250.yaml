# CK61250 longitudinal feed axis: dual-motor anti-backlash rack-and-pinion drive.
# One file for every node ("/**" matches them all). Each value: unit in its name, source after '#'.
# "REF" is docs/reference.md (the drive's numbers and formulas). Derived values (reflected
# inertia, contact ratio, mesh stiffness, mesh frequency, modes) are computed by
# ck_contract.derived, never typed here.
/**:
  ros__parameters:
    control:
      period_s: 0.001             # 1 kHz control, as the paper's co-simulation step (REF §1)
      drive: dual                 # dual = master + slave preload; single = one motor, commissioned cascade; single_pid = the paper's baseline PID
    plant:
      substeps: 10                # fixed-step RK4 substeps per control period (convergence: tests/unit/plant)
      seed: 1                     # seed of the sensors' errors and noise (scale grade error and phases, scale and thermometer noise)
    motor:
      inertia_kgm2: 0.00636       # Siemens 1FT7086 class rotor inertia (REF §2)
      viscous_Nms_per_rad: 0.002  # bearing + iron losses, assumed (≈ 0.2 Nm at 1000 rpm)
      torque_limit_Nm: 120.0      # 1FT7086 Mmax (REF §2)
      rated_torque_Nm: 28.0       # 1FT7086 M0 (REF §2)
      max_speed_rad_s: 471.0      # 4500 rpm mechanical limit of the class, assumed
      torque_constant_Nm_per_A: 2.64  # 1FT7086-AC7 k_T = M0 / I0 = 28 Nm / 10.6 A rms (REF §5 motor for losses); analysis drive_cost only
      phase_resistance_ohm: 0.46  # 1FT7086-AC7 R_ph at 20 degC, copper loss 3 R_ph I^2 (REF §5 motor for losses); analysis drive_cost only
    servo:
      natural_freq_Hz: 600.0      # torque-loop (current loop) bandwidth of a 1FT7 drive, second-order lag (paper §4.1)
      damping_ratio: 0.7          # paper §4.1 servo model damping
      setpoint_filter_Hz: 0.0     # current-setpoint band-stop on the master's torque command, centre (SINAMICS filter type, REF §5); 0: off. ckdrive design computes what 120 Hz does to the torque break
      setpoint_filter_damping: 0.3  # its denominator damping: the width of the stop band
      setpoint_filter_depth: 0.2  # its gain at the centre (numerator / denominator damping)
    reducer:
      ratio: 50.0                 # two-stage planetary; 50 keeps thrust + preload under Mmax (REF §2 warning)
      efficiency: 0.95            # WITTENSTEIN SP+ class (REF §2)
      stiffness_Nm_per_rad: 1.4e+7 # output torsional stiffness, high-torque planetary class (REF §2 table)
      damping_ratio: 0.03         # structural damping of the branch spring, assumed (steel gearing 0.02-0.05)
      backlash_arcmin: 1.0        # output backlash, 1-3 arcmin class (REF §2)
    gear:
      module_m: 0.008             # paper: module 8 mm
      teeth: 20                   # paper: 20 pinion teeth
      pressure_angle_deg: 20.0    # standard involute (REF §2)
      face_width_m: 0.08          # 10 x module (REF §2)
      helix_angle_deg: 0.0        # spur rack; overlap ratio reported when set
      addendum_coef: 1.0          # standard tooth ha* = 1 (REF §2 contact ratio: ra1 = 88 mm, ha2 = 8 mm)
      single_pair_stiffness_N_per_mm_um: 14.2  # c' ISO 6336-1 method B, z = 20, x = 0, rack (REF §2)
      stiffness_model: fourier    # Fourier series of the rectangular wave (fourier_harmonics terms): load sharing ramps over tip relief as in real teeth, and RK4 converges at its order; rectangular (ideal wave) and mean also available
      fourier_harmonics: 5        # harmonics kept when stiffness_model = fourier
      backlash_m: 0.00015         # circumferential rack-pinion backlash at the pitch line, 0.1-0.2 mm for m = 8 (REF §2)
      pinion_spacing_m: 0.16      # centre distance of the two pinions = pitch diameter (paper §2.1)
    rack:
      mount_stiffness_N_per_m: 5.0e+9  # rack segment + bolted mounting, per pinion contact, assumed
      pitch_error_amplitude_m: 2.0e-6 # single pitch deviation, periodic per tooth, ISO 1328 grade 5-6 class, assumed
      cumulative_pitch_error_m_per_m: 4.0e-6  # cumulative pitch error along the rack, assumed
    carriage:
      mass_kg: 10000.0            # not published for CK61250; 8-15 t assumed (REF §2)
      structure_stiffness_N_per_m: 2.0e+10  # tool-to-scale-head structure, elastic error under cutting load, assumed
    friction:
      mu: 0.003                   # rolling guides 0.002-0.004 (REF §2)
      drag_N: 500.0               # way-cover drag (REF §2)
      breakaway_ratio: 1.5        # breakaway / Coulomb force, Simscape form (REF §3)
      breakaway_velocity_m_s: 0.001  # Stribeck breakaway velocity (REF §3)
      viscous_Ns_per_m: 2000.0    # guide + seal viscous loss, assumed
    thermal:
      expansion_per_K: 11.7e-6    # steel (paper, REF §1)
      temperature_rise_K: 0.0     # bed/scale temperature rise reached at rise_time_s (scenarios set it)
      rise_time_s: 10.0           # linear rise from 0 to temperature_rise_K over this time
      reference_position_m: 0.0   # scale zero: thermal growth alpha * (x - x0) * dT
      initial_temperature_C: 20.0  # bed temperature at t = 0, where the scale is exact (ISO 1 reference temperature)
      sensor_time_constant_s: 10.0  # bed thermometer first-order lag: a Pt100 measuring insert (DIN 43762) has t0.5 = 6-9 s in the DIN EN 60751 test, tau = t0.5 / ln 2 ~ 10 s
      sensor_noise_K: 0.005       # bed thermometer noise, standard deviation (assumed: Pt100 on a 16-bit RTD input)
      sensor_resolution_K: 0.01   # bed thermometer resolution (assumed: 16-bit RTD input, 0.01 K steps)
    scale:
      resolution_m: 1.0e-7        # linear scale 0.1 um resolution (Heidenhain LB class)
      accuracy_grade_m: 3.0e-6    # accuracy grade +-3 um over any 1 m, the better grade of long scales (AMO LMB steel tape +-3 um/m; Heidenhain LB +-5 um) (REF §5 linear scale)
      signal_period_m: 2.0e-5     # 20 um signal period (Heidenhain LS/LC class, REF §5)
      interpolation_error_m: 2.0e-7  # error within one signal period ~ +-0.2 um (Heidenhain LS/LC, 1 % of the period, REF §5)
      noise_m: 5.0e-9             # reading noise, standard deviation (assumed: 1 Vpp signals at ~60 dB SNR give ~1 mrad of electrical angle, 20 um / 2 pi x 1e-3 ~ 3 nm; rounded up)
    master:
      position_gain_per_s: 66.9   # Kp position loop (ckdrive design tuner: 62 deg phase margin)
      velocity_ff: 1.0            # Kvff: 1 with acceleration feedforward, as CNCs run it (paper 0.95 without: with a PI speed loop 1 - Kvff winds the integrator by (1 - Kvff) x travel, unwound after every stop)
      accel_ff: 1.0               # torque feedforward from reference acceleration (on, as CNCs run it; off in the paper)
      speed_gain_Nms_per_rad: 6.17  # speed PI gain (ckdrive design tuner: crossover 0.28 x first mode, fixed by the standstill requirement; the speed loop alone keeps 33 deg, the torque-command break 6.7 dB / 31 deg, see ckdrive design)
      speed_integral_time_s: 0.0248  # speed PI integral time (ckdrive design tuner: 4 / speed crossover)
      dob_compensation: true      # add the DOB estimate as torque feedforward
      thermal_compensation: false  # temperature compensation: reference offset -alpha (x_ref - x0) (T_f - T_ref), T_f the bed thermometer's reading smoothed by thermal_filter_time_s, as a CNC's temperature-compensation table (off: the paper's runs)
      thermal_expansion_per_K: 11.7e-6  # compensation coefficient alpha (commissioned: the bed's steel, thermal.expansion_per_K)
      thermal_reference_position_m: 0.0  # compensation zero x0 (commissioned: the scale's fixed point, thermal.reference_position_m)
      thermal_reference_temperature_C: 20.0  # T_ref, the temperature the compensation is zero at (ISO 1: 20 C)
      thermal_filter_time_s: 1.0  # first-order smoothing of the reading before it is applied (a CNC changes a compensation value gradually): cuts the 0.005 K noise to ~1e-4 K and the 0.01 K steps to a smooth change, for 1 s more lag (the sensor's is 10 s); 0: the raw reading
      thermal_rest_step_m: 2.5e-7  # while the programmed reference rests the compensation changes only in steps of this much offset (half the +-0.5 um standstill bound): a continuously changing offset at rest makes the carriage creep by stick-slip (2.2 um in the ISO hold with 2 K of drift); 0: continuously
      friction_ff_N: 1360.0       # Coulomb friction feedforward, estimated: guides mu m g + drag 794 N plus the reducers' meshing loss at 5 kN preload (~570 N) (REF §5 friction compensation); the constant-speed runs (ckdrive run friction_id) identify 1302 N, +x 94 N above -x (docs/results.md)
      friction_ff_viscous_Ns_per_m: 3560.0  # viscous feedforward, estimated: guides 2000 plus both motors' bearing loss 1560 N s/m (friction_id: 3598)
      friction_ff_velocity_m_s: 0.0001  # tanh smoothing speed of the feedforward through zero, the guide's own Coulomb band
      friction_ff_stribeck_N: 397.0  # Stribeck rise of the feedforward, breakaway less Coulomb (the guides' (1.5 - 1) 794 N; friction_id: 396.8)
      friction_ff_stribeck_velocity_m_s: 0.001  # breakaway velocity of the Stribeck rise (the guides'; friction_id: 0.001)
      reversal_pulse_m_s: 0.0     # speed-setpoint pulse at a reversal (SINUMERIK MD32520 class), set from the circularity or reversal measurement at commissioning (0: off)
      reversal_pulse_time_s: 0.008  # decay time of the pulse (SINUMERIK 840C guidance: start at 8 ms, REF §5)
      rest_window_m: 1.0e-5       # standstill rule applies within the in-position window (SINUMERIK MD36010 default 0.01 mm)
      rest_delay_s: 0.0           # the standstill rule starts once the reference has rested this long; 0: the step after it arrives, holding the compensation as it was while moving (a delay holds part of the feedforward's fall, which the observer's image of it has not yet followed: 10 ms gave 0.58 um in the ISO hold)
      rest_integral_factor: 1.0   # speed-integrator rate at standstill (Heidenhain: reduce the standstill integral factor, REF §5)
    slave:
      force_gain: 0.266           # force-loop gain, N per N error scaled to torque (ckdrive design tuner: largest keeping the closed force loop <= -3 dB from 50 Hz up and GM >= 12 dB, PM >= 45 deg at the force input; the 12 dB binds)
      force_integral_time_s: 0.000955  # force-loop integral time (ckdrive design tuner: 0.3 / (2 pi 50 Hz))
      speed_sync_gain_Nms_per_rad: 4.76  # speed coupling to the master motor (ckdrive design tuner: damping 0.65 of the slave branch mode)
      preload_strategy: adaptive  # fixed (FANUC/Heidenhain constant tension); adaptive: max(min_N, ratio * |DOB estimate|) (paper); acceleration_aware: adaptive + carriage mass * reference deceleration (Fagor/Andantex: preload above the deceleration force, REF §5); load_release: fixed bias released above release_torque_Nm (Kollmorgen RDP, REF §5)
      preload_fixed_N: 8000.0     # fixed preload and load_release bias; paper runs show 5-10 kN
      preload_min_N: 5000.0       # adaptive floor (paper: 5-10 kN seen)
      preload_ratio: 0.15         # adaptive share of |cutting force estimate|, paper 15-20 %
      preload_rate_N_per_s: 50000.0  # rate limit so the preload never kicks
      contact_margin_N: 500.0     # least force either pinion must keep on its flank (acceptance margin; analysis "contact")
      release_torque_Nm: 28.0     # load_release: bias released when the axis's torque demand (both motors) exceeds it; 1FT7086 M0, what one motor holds continuously (REF §5 motor)
      engage_torque_Nm: 20.0      # load_release: bias engaged again below it (hysteresis 8 Nm = 5 kN at the rack, above the demand's ripple in the cut, ckdrive choice)
    dob:
      cutoff_Hz: 5.0              # Q-filter cut-off g / (2 pi): a scale-fed observer at 20 Hz leaves 7 dB of gain margin at the scale; 5 Hz keeps 12 dB there at a useful speed crossover (ckdrive design)
      nominal_mass_scale: 1.0     # nominal mass M_n = scale * (carriage + reflected motors)
      velocity_source: scale      # scale: differentiated linear scale; motor: master motor speed (unstable here, see ck_dob_pkg.stage)
    single:                       # one-motor axis as industry commissions it: the master's cascade on one motor, no observer
      position_gain_per_s: 77.1   # Kp (ckdrive design tuner: the paper's 50 deg phase margin on the one-motor drive, broken at its dual position feedback)
      speed_gain_Nms_per_rad: 3.83  # speed PI on its own motor encoder (ckdrive design tuner: the largest crossover keeping the speed loop's 45 deg)
      speed_integral_time_s: 0.0334  # speed PI integral time (ckdrive design tuner: 4 / speed crossover)
      friction_ff_N: 830.0        # Coulomb friction feedforward of one motor: guides 794 N plus one reducer's meshing loss (friction_id --drive single: 831.6)
      friction_ff_viscous_Ns_per_m: 2780.0  # viscous feedforward: guides 2000 plus one motor's bearing loss 780 N s/m (friction_id --drive single: 2921)
      dual_feedback_time_s: 0.0519  # dual position feedback: scale below 1 / (2 pi tau), motor encoder above, backlash compensation on the motor side by the reference direction (FANUC dual position feedback class; ckdrive design tuner: 4 / Kp)
      backlash_smoothing_time_s: 0.01  # the backlash compensation moves through two 10 ms lags: the motor crosses the play in about 40 ms without a torque spike at the flank (CNCs apply it in portions per cycle)
    baseline:
      kp_N_per_m: 1.03e+7          # PID proportional gain (ckdrive design tuner: 50 deg phase margin, 6 dB gain margin)
      ki_N_per_m_s: 9.53e+7        # PID integral gain (ckdrive design tuner: Ti = 4 / crossover)
      kd_Ns_per_m: 4.31e+5         # PID derivative gain (ckdrive design tuner: lead for the 50 deg target)
      derivative_filter_Hz: 300.0 # first-order filter on the derivative
    protection:
      following_error_limit_m: 0.005  # drive trips when |x_ref - x_scale| exceeds it
      state_limit_m: 10.0         # a carriage |position| beyond it is divergence
      angle_limit_rad: 6250.0     # a motor |angle| beyond it is divergence: the same 10 m at the pitch line (i / r = 50 / 0.08 m)
      torque_limit_time_s: 0.5    # trip when the master's torque command sits at motor.torque_limit_Nm this long (ckdrive choice: no move of this axis needs the limit; the built-in scenarios never reach it)
      oscillation_window_s: 1.0   # unstable-loop trip: window in which the master's torque swings between +-motor.rated_torque_Nm are counted
      oscillation_reversals: 5    # more swings than this in the window trip the drive (ckdrive choice: the built-in scenarios swing at most once in any second)
    lockstep:
      timeout_s: 10.0             # a node waiting longer than this for a step's input aborts the run (room for a loaded 2-core machine)
      start_timeout_s: 120.0      # longest wait at the start barrier (s): node processes start, import and discover; an outside node is started by hand
      pace: 0.0                   # wall-clock pace of the plant's steps: 0 = as fast as possible, 1 = real time, F = F times real time
      on_deadline_miss: wait      # a step whose inputs are in after its deadline: wait (exact lockstep) or hold (integrate with the last commands, never stall)
      realtime_priority: 0        # paced runs only: SCHED_FIFO priority (1..99) of the launcher and every node process; 0 = ordinary scheduling
    run:
      scenario: reversal_disturbance  # which built-in scenario the nodes play (ckdrive scenarios lists them); unused when scenario_file is set
      scenario_file: ""           # optional JSON scenario file, played instead of the built-in one ("" = none)
