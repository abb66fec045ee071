# One experience's pose at creation and after the latest optimisation (metres, radians).
uint32 id
geometry_msgs/Pose2D created
geometry_msgs/Pose2D optimised
