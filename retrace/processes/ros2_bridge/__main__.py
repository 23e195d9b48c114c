"""``python -m retrace.processes.ros2_bridge``: the ROS 2 bridge."""

from retrace.processes.ros2_bridge.node import main

raise SystemExit(main())
