# Sent by the experience map after every optimisation; the attractor rewrites every stored
# HD and grid phase from it (Zeng, Li, Si, section 2.3). header.stamp = stamp of the action
# (loop closure) that triggered the optimisation.
Header header
ExperienceCorrection[] experience
