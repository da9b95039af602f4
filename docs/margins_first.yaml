# The gains the tuner gives when every break's margins come first (ck_analysis.design.tuning.MARGINS_FIRST):
# the speed-loop crossover is solved for the largest fraction of the first mode that keeps 12 dB / 45 deg
# at the torque command as well as at the scale (0.116 x first mode; 0.117 from these three-digit gains;
# the defaults fix 0.28),
# and the position gain for the paper's 62 deg. The torque-command break is then met; the standstill is
# not. docs/results.md runs it beside the defaults:
#   ckdrive design --params docs/margins_first.yaml
#   ckdrive run step --params docs/margins_first.yaml
/**:
  ros__parameters:
    master:
      position_gain_per_s: 35.5
      speed_gain_Nms_per_rad: 2.57
      speed_integral_time_s: 0.0597
    slave:
      force_gain: 0.264
