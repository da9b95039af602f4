# The master and slave laws as the paper sets them, over the CK61250 defaults: no friction
# feedforward, no acceleration feedforward, Kvff 0.95, a 20 Hz disturbance observer, no standstill
# rule, and the gains the tuner gave those laws. docs/results.md runs it beside the defaults
# ("before" and "after" commissioning): ckdrive run step --params docs/paper_law.yaml
/**:
  ros__parameters:
    master:
      position_gain_per_s: 70.3
      velocity_ff: 0.95
      accel_ff: 0.0
      speed_gain_Nms_per_rad: 6.29
      speed_integral_time_s: 0.0244
      friction_ff_N: 0.0
      friction_ff_viscous_Ns_per_m: 0.0
      friction_ff_stribeck_N: 0.0
      reversal_pulse_m_s: 0.0
      rest_delay_s: 10.0
    slave:
      force_gain: 0.283
    dob:
      cutoff_Hz: 20.0
