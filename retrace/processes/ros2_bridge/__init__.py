"""The ROS 2 bridge: retrace commands to a ROS 2 robot over Zenoh, its odometry, camera and status back."""
