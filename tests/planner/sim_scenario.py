"""Teach a route by a scripted drive in the simulator, then repeat it closed loop (in process).

The simulator (retrace.sim: raycast camera, SimulatedRobot with odometry scale error) is driven
with the planner core (RepeatLocaliser) and the paper's SMC (retrace.core.control) at 200 Hz
simulation, 50 Hz odometry, 15 Hz camera. No processes, no clock: everything from sim time.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from retrace.core.control.errors import TrackingReference, TrackingState
from retrace.core.control.law import make_law
from retrace.core.control.limits import CommandLimits
from retrace.core.fields import by_name
from retrace.core.localisation import FINISHED, RepeatLocaliser
from retrace.core.localisation.keyframes import keyframe_due, zeroed
from retrace.core.planner_config import PlannerConfig
from retrace.core.vision import preprocess
from retrace.route.bank import prepare_banks
from retrace.sim.renderer import CameraParams, render
from retrace.sim.robot import SimulatedRobot
from retrace.sim.world import load_world

STEP_S = 0.005
ODOM_EVERY = 4  # 50 Hz
CAMERA_EVERY = 7  # ≈ 30 Hz
TEACH_START = (2.0, 1.5, 0.0)


def teach_command(t: float) -> tuple[float, float]:
    """Straight, a left arc, a right arc, straight (≈ 9 m along the hall's lower corridor)."""
    if t < 4.0:
        return 0.3, 0.0
    if t < 8.0:
        return 0.3, 0.12
    if t < 12.0:
        return 0.3, -0.12
    return 0.3, 0.0


@dataclasses.dataclass
class Taught:
    poses: np.ndarray  # keyframe poses, zeroed odometry
    images: np.ndarray  # normalised keyframe images
    truth: np.ndarray  # dense true teach path (x, y)


@dataclasses.dataclass
class Repeat:
    truth: np.ndarray  # true repeat poses (x, y, yaw) at odometry rate
    cross_track_m: np.ndarray  # distance of the true pose to the true taught path
    along_error_m: np.ndarray  # belief arc length − true arc length
    heading_corrections: np.ndarray
    along_corrections: np.ndarray
    final_state: str
    start_segment: int  # where global localisation put the robot
    start_keyframe_truth: int  # the keyframe nearest the true start
    lateral_corrections: np.ndarray  # the offset filter's (0 without it)


def _camera(world, pose) -> np.ndarray:
    return preprocess(render(world, pose, CameraParams()))


def teach(duration_s: float = 30.0, seed: int = 1) -> Taught:
    world = load_world(None)
    robot = SimulatedRobot("indoor", seed, start_pose=TEACH_START)
    cfg = PlannerConfig()
    poses, images, truth, zero, last = [], [], [], None, None
    for k in range(int(duration_s / STEP_S)):
        robot.step(*teach_command(k * STEP_S), STEP_S)
        gt = robot.ground_truth()
        truth.append((gt.x_m, gt.y_m))
        if k % CAMERA_EVERY == 0:
            o = robot.odometry()
            zero = zero or (o.x_m, o.y_m, o.yaw_rad)
            pose = zeroed(zero, (o.x_m, o.y_m, o.yaw_rad))
            if keyframe_due(last, pose, cfg.teach.keyframe_distance_m, cfg.teach.keyframe_angle_deg):
                poses.append(pose)
                images.append(_camera(world, (gt.x_m, gt.y_m, gt.yaw_rad)))
                last = pose
    return Taught(np.array(poses), np.stack(images), np.array(truth))


def _project(path_xy: np.ndarray, cumulative: np.ndarray, x: float, y: float) -> tuple[float, float]:
    """(distance to the polyline, arc length of the nearest point)."""
    a, b = path_xy[:-1], path_xy[1:]
    ab = b - a
    t = np.clip(np.sum((np.array([x, y]) - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-12), 0, 1)
    nearest = a + t[:, None] * ab
    d = np.hypot(nearest[:, 0] - x, nearest[:, 1] - y)
    i = int(np.argmin(d))
    return float(d[i]), float(cumulative[i] + t[i] * math.hypot(*ab[i]))


def repeat(taught: Taught, config: PlannerConfig, odom_scale: float = 1.1, lateral_m: float = 0.3,
           yaw_deg: float = 10.0, duration_s: float = 45.0, seed: int = 2, start_sample: int = 0) -> Repeat:
    world = load_world(None)
    x0, y0 = taught.truth[start_sample]
    dx, dy = taught.truth[start_sample + 20] - taught.truth[start_sample]
    th0 = math.atan2(dy, dx) if start_sample else TEACH_START[2]
    start = (x0 - lateral_m * math.sin(th0), y0 + lateral_m * math.cos(th0), th0 + math.radians(yaw_deg))
    c, s = math.cos(TEACH_START[2]), math.sin(TEACH_START[2])
    keyframes_world = np.array([(TEACH_START[0] + c * px - s * py, TEACH_START[1] + s * px + c * py)
                                for px, py, _ in taught.poses])
    start_keyframe = int(np.argmin(np.hypot(*(keyframes_world - np.array([x0, y0])).T)))
    start_segment = -1
    robot = SimulatedRobot("indoor", seed, start_pose=start, odom_scale=odom_scale)
    bank, near = prepare_banks(taught.images, config)
    loc = RepeatLocaliser(taught.poses, bank, config, near)
    law = make_law("smc", CommandLimits.for_robot(config.reference.speed_mps + 0.1))
    path = taught.truth
    cumulative = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    command = (0.0, 0.0)
    ref = None
    truth, cross, along, rcs, dcs, lats = [], [], [], [], [], []
    for k in range(1, int(duration_s / STEP_S)):
        robot.step(*command, STEP_S)
        stamp = round(k * STEP_S * 1e9)
        gt = robot.ground_truth()
        if k % CAMERA_EVERY == 0:
            result = loc.on_image(stamp, _camera(world, (gt.x_m, gt.y_m, gt.yaw_rad)))
            if start_segment < 0 and loc.state != "idle":
                start_segment = loc.segment
            if result is not None:
                rcs.append(result.heading_correction_rad)
                dcs.append(result.along_path_correction_m)
                lats.append(result.lateral_correction_m)
        if k % ODOM_EVERY == 0:
            o = robot.odometry()
            ref = loc.on_odometry(stamp, (o.x_m, o.y_m, o.yaw_rad))
            if ref is not None:
                vx, om = robot.model_velocity
                state = TrackingState(o.x_m, o.y_m, o.yaw_rad, vx * odom_scale, om * odom_scale)
                target = by_name(TrackingReference, ref)
                c = law.step(state, target, ODOM_EVERY * STEP_S)
                command = (c.vx_mps, c.omega_radps)
            d, s_true = _project(path, cumulative, gt.x_m, gt.y_m)
            truth.append((gt.x_m, gt.y_m, gt.yaw_rad))
            cross.append(d)
            along.append(loc.path.arc_at(loc.progress_lambda) - s_true)
            if loc.state == FINISHED:
                break
    return Repeat(np.array(truth), np.array(cross), np.array(along), np.array(rcs), np.array(dcs), loc.state,
                  start_segment, start_keyframe, np.array(lats))
