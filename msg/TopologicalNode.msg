uint32 id
geometry_msgs/Pose pose
