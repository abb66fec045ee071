# The odometry's distance calibration of the synthetic `irat` preset's robot (the 16-minute bag `cogmap run`
# makes), whose wheel odometry reads distance 8 % short, a scale no loop closure can observe.
#
# Measured with `cogmap evaluate --truth` on that bag run with the defaults, against the first 218 s of its
# ground truth only (as much as the real iRat bag's overhead camera covers): the Sim(2) scale 1.085. Checked
# on seeds 2 and 3 of the same preset: see the README, "Calibrating the noise model and the distance to the
# robot". For the real iRat, measure your own the same way (the scale times the value the run used).
# Use it on top of the defaults: `cogmap run BAG --config config/calibration/irat-distance.yaml`.
odometry:
  distance_scale: 1.085
