"""The wheel odometry's drift over a scripted teach drive, in one process: the simulated robot
driven by the scripted teacher's follower at the teach drive's rates (commands at 50 Hz, the
plant at 200 Hz), without the bus. The terrains are calibrated with it against the one drift the
paper measured (RTK ground truth, Section V-B): 0.502 m indoors and 0.904 m on wet grass over its
44 m teach route. Here the route is the built-in one scaled to 44 m (same shape, same turns).
"""

from __future__ import annotations

import dataclasses
import math

from retrace.core.angles import wrap_angle
from retrace.sim.robot import STEP_S, SimulatedRobot
from retrace.sim.route_plan import RoutePlan, builtin_route, expand, scaled
from retrace.sim.scripted_drive import FollowerState, TeachDriveParams, teach_command
from retrace.sim.terrain import motion_gate

#: Length of the paper's outdoor teach route (Section V-B).
PAPER_ROUTE_M = 44.0
#: Commands per plant step: the teach drive's 50 Hz against the simulator's 200 Hz.
STEPS_PER_COMMAND = 4


@dataclasses.dataclass(frozen=True)
class TeachDrift:
    """One teach drive: final odometry error against the truth, and the terrain's peaks on the way."""

    drift_m: float              # final odometry position vs ground truth
    heading_error_deg: float    # final odometry heading − true heading
    distance_m: float           # truly travelled
    duration_s: float
    slip_peak: float            # largest slip ratio while moving
    skid_peak_mps: float        # largest gated skid speed while moving


def paper_route() -> RoutePlan:
    """The built-in route scaled to the paper's 44 m."""
    return scaled(builtin_route(), PAPER_ROUTE_M)


def drive_teach(terrain: str, seed: int, plan: RoutePlan | None = None,
                speed_mps: float = TeachDriveParams.speed_mps, max_duration_s: float = 600.0) -> TeachDrift:
    """Drive ``plan`` (default :func:`paper_route`) on ``terrain`` with ``seed`` at the teach
    drive's ``speed_mps``; the drift at the end."""
    plan = plan or paper_route()
    params = dataclasses.replace(TeachDriveParams(), speed_mps=speed_mps)
    path = expand(plan)
    robot = SimulatedRobot(terrain, seed, start_pose=(plan.start_x_m, plan.start_y_m, plan.start_yaw_rad))
    follower, command, steps = FollowerState(), (0.0, 0.0), 0
    slip_peak = skid_peak = 0.0
    while not follower.done and steps * STEP_S < max_duration_s:
        if steps % STEPS_PER_COMMAND == 0:
            truth = robot.ground_truth()
            vx, omega, follower = teach_command(path, follower, truth.x_m, truth.y_m, truth.yaw_rad, params)
            command = (vx, omega)
        robot.step(*command)
        steps += 1
        gate = motion_gate(*robot.model_velocity)
        if gate > 0.1:  # moving: 1 cm/s or more
            slip_peak = max(slip_peak, robot.slip.slip)
            skid_peak = max(skid_peak, abs(gate * robot.slip.skid_mps))
    if not follower.done:
        raise RuntimeError(f"teach drive on {terrain} (seed {seed}) not done in {max_duration_s:.0f} s")
    odometry, truth = robot.odometry_in_world(), robot.ground_truth()
    return TeachDrift(robot.drift_m(), math.degrees(wrap_angle(odometry.yaw_rad - truth.yaw_rad)),
                      robot.distance_m, steps * STEP_S, slip_peak, skid_peak)
