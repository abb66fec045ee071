# The odometry calibration of the synthetic `hard` preset's robot (`cogmap simulate --preset hard`), whose
# wheel odometry reads distance 15 % short and whose yaw-rate bias walks between 0.006 and 0.05 rad/s.
#
# Measured with `cogmap evaluate --truth` on that preset's seed-1 bag: the distance scale on the run with
# the defaults against the first 218 s of its ground truth only (as much as the real iRat bag's overhead
# camera covers), the σ on the run with that scale (the whole run). Checked on seeds 2 and 3 of the same
# preset: see the README, "Calibrating the noise model and the distance to the robot".
# Use it on top of the defaults: `cogmap run BAG --config config/calibration/hard.yaml`.
odometry:
  distance_scale: 1.175
expmap:
  # odometry links vs ground truth: RMS of the along- and across-track σ 0.98 mm, heading 9.6 mrad
  link_sigma_xy_m: 0.000977
  link_sigma_theta_rad: 0.00964
  # loop-closure links vs ground truth: along σ 14.5 mm, across 15.6 mm, heading 48 mrad
  closure_sigma_along_m: 0.0145
  closure_sigma_across_m: 0.0156
  closure_sigma_theta_rad: 0.0483
