"""ROS 2 on the wire, without ROS: message types and CDR (``types``), topic names and Zenoh keys
of the two wire profiles (``names``), rmw_zenoh's sample attachment (``attachment``) and graph
liveliness tokens (``liveliness``), retrace ↔ ROS 2 message conversion (``convert``) and the
robot-side view of stamped commands (``drive_controller``).

Pure functions and dataclasses: no Zenoh session, no clock. The formats and where they come
from are in ``docs/ros2.md``.
"""
