# The map's noise model calibrated for the `ideal` simulator preset's robot, whose odometry is exact to
# 0.1 mm a link: the defaults in config/irat.yaml are the iRat's (2 mm, 8 mrad a link), 20-80 times too
# loose for it, so its loop closures pull a map of perfect odometry away from dead reckoning.
#
# Every value is measured with `cogmap evaluate --truth` on one bag of that robot
# (`cogmap simulate --preset ideal --duration 300`, seed 1) run with the defaults, and is checked on two
# others (seeds 2 and 3): see the README, "Calibrating the noise model and the distance to the robot".
# Use it on top of the defaults: `cogmap run BAG --config config/calibration/ideal.yaml`.
expmap:
  # odometry links vs ground truth: along σ 0.026 mm, across 0.106 mm (RMS of the two), heading 0.084 mrad
  link_sigma_xy_m: 0.000077
  link_sigma_theta_rad: 0.000084
  # loop-closure links vs ground truth: along σ 15.3 mm, across 18.4 mm, heading 39 mrad
  closure_sigma_along_m: 0.0153
  closure_sigma_across_m: 0.0184
  closure_sigma_theta_rad: 0.039
  # revisits' variance components: common σ_c along 7.1 mm, across 18.9 mm (held just below the closures'
  # 18.4 mm, the most it may be), heading 15.8 mrad
  closure_revisit_offset: true
  closure_revisit_sigma_along_m: 0.0071
  closure_revisit_sigma_across_m: 0.018
  closure_revisit_sigma_theta_rad: 0.0158
