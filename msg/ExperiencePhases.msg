# The attractor network's stored phases of every experience (radians, [0, 2pi)), in id order:
# at creation ("locally anchored") and after the latest map correction ("global").
# Published on <root>/Attractor/Phases after every correction and when the input ends.
Header header
uint32[] id
float64[] hd_created
float64[] grid_x_created
float64[] grid_y_created
float64[] hd_corrected
float64[] grid_x_corrected
float64[] grid_y_corrected
