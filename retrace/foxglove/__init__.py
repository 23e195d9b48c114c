"""retrace messages as Foxglove channels: one translation, used by the live `retrace view` server
and by `retrace export --foxglove`, so both show the same channels, schemas, frames and logs.

Frames: ``world`` (the simulator's ground truth) → ``odom`` (wheel odometry's frame, aligned with
the world at the first ground-truth pose) → ``base_link`` (the robot by odometry), and
``odom`` → ``route`` (the taught route's frame as the planner has placed it). Every Foxglove
message is logged at its retrace message's stamp: one clock, sim time in a simulation.
"""
