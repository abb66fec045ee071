//! Synthetic iRat-like maze, camera renderer and odometry drift, written as a ROS 1 bag.
