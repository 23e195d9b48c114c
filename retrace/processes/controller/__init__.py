"""Controller process: runs one control law (SMC or baseline) at a fixed rate on odometry and
the planner's reference, publishing its candidate command on ``cmd_vel/<name>``."""
