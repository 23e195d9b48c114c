"""The simulated plant: x0 sign, reduction to eq. (1), determinism, slip-blind wheels, drift per terrain."""

from __future__ import annotations

import math

import pytest

from retrace.core import ssmr
from retrace.jackal.kinematics import WHEEL_RADIUS_M, wheel_speeds_from_twist
from retrace.sim.robot import STEP_S, OdometryNoise, SimulatedRobot
from retrace.sim.terrain import TerrainMap, TerrainPatch, terrain
from retrace.sim.wheels import SimulatedWheels


def _hold(robot: SimulatedRobot, vx: float, omega: float) -> None:
    """Put the robot at the steady velocities (vx, ω) of eq. (2)."""
    x, y, yaw, _, _ = robot.state
    robot.state = (x, y, yaw, vx, omega)


def _run_steady(robot: SimulatedRobot, vx: float, omega: float, t_s: float, dt_s: float) -> None:
    _hold(robot, vx, omega)
    vx_r, om_r = ssmr.steady_state_reference(vx, omega, robot.params)
    for _ in range(round(t_s / dt_s)):
        robot.step(vx_r, om_r, dt_s)


@pytest.mark.parametrize(("yaw", "expected"), [(0.0, (0.0, -0.05)), (math.pi / 2, (0.05, 0.0))])
def test_x0_sign_turn_on_the_spot_swings_the_reference_point_right(yaw: float, expected: tuple[float, float]) -> None:
    # docs/ssmr-model-and-sim.md §2.4 cases 1–2: x0 = +0.05 m, vx = 0, ω = +1 rad/s
    robot = SimulatedRobot("none", start_pose=(0.0, 0.0, yaw), odom_noise=OdometryNoise(0, 0))
    _run_steady(robot, 0.0, 1.0, 0.001, 0.001)
    gt = robot.ground_truth()
    assert (gt.x_m / 0.001, gt.y_m / 0.001) == pytest.approx(expected, abs=1e-3)
    assert gt.vy_mps == pytest.approx(-0.05, abs=1e-9)  # v_y = −x0·ω: the body moves to its right


def test_straight_motion_does_not_depend_on_x0() -> None:
    # §2.4 case 3
    ends = []
    for x0 in (-0.1, 0.05, 0.15):
        robot = SimulatedRobot("none", x0_m=x0, start_pose=(0.0, 0.0, 0.3))
        _run_steady(robot, 0.5, 0.0, 1.0, STEP_S)
        ends.append((robot.ground_truth().x_m, robot.ground_truth().y_m))
    assert ends[0] == pytest.approx(ends[1], abs=1e-12)
    assert ends[2] == pytest.approx(ends[1], abs=1e-12)
    assert ends[0] == pytest.approx((0.5 * math.cos(0.3), 0.5 * math.sin(0.3)), abs=1e-9)


def test_circle_about_the_icr() -> None:
    # §2.4 case 4: quarter turn ends at (0.65, 0.55, π/2), full turn back at the start
    robot = SimulatedRobot("none")
    _run_steady(robot, 0.3, 0.5, math.pi / (2 * 0.5), 0.001 * math.pi)  # exact multiple of the step
    gt = robot.ground_truth()
    assert (gt.x_m, gt.y_m, gt.yaw_rad) == pytest.approx((0.65, 0.55, math.pi / 2), abs=1e-9)
    _run_steady(robot, 0.3, 0.5, 3 * math.pi / (2 * 0.5), 0.001 * math.pi)
    assert math.hypot(robot.state[0], robot.state[1]) < 1e-9


def test_with_every_layer_off_the_truth_is_eq1_integrated_by_step_rk4() -> None:
    robot = SimulatedRobot("none", seed=3)
    state = ssmr.State()
    for k in range(2000):
        vx_r, om_r = (0.4 + 0.3 * math.sin(k / 150), 1.2 * math.cos(k / 90)) if k % 400 < 300 else (0.0, 0.0)
        robot.step(vx_r, om_r, STEP_S)
        state = ssmr.step_rk4(state, vx_r, om_r, ssmr.PLANT_PARAMS, ssmr.NOMINAL_X0_M, STEP_S)
    x, y, yaw, vx, om = robot.state
    assert (x, y, yaw, vx, om) == pytest.approx(
        (state.x_m, state.y_m, state.yaw_rad, state.vx_mps, state.omega_radps), abs=1e-12)
    assert math.hypot(x, y) > 1.0  # it really moved


def _trajectory(terrain_name: str, seed: int, steps: int = 1500) -> list[tuple[float, ...]]:
    robot = SimulatedRobot(terrain_name, seed)
    out = []
    for k in range(steps):
        robot.step(0.5, 0.8 if k > 700 else 0.0)
        gt = robot.ground_truth()
        out.append((gt.x_m, gt.y_m, gt.yaw_rad, robot.wheel_reading().left_travel_rad))
    return out


def test_same_seed_same_trajectory_other_seed_other_trajectory() -> None:
    a, b, c = _trajectory("wet-grass", 7), _trajectory("wet-grass", 7), _trajectory("wet-grass", 8)
    assert a == b
    assert a != c
    assert max(abs(p[0] - q[0]) + abs(p[1] - q[1]) for p, q in zip(a, c, strict=True)) > 1e-3


def test_wheel_travel_does_not_see_slip() -> None:
    robot = SimulatedRobot("wet-grass-harsh", seed=1, odom_noise=OdometryNoise(0, 0))
    for _ in range(4000):  # 20 s at 0.5 m/s
        robot.step(0.5, 0.0)
    reading = robot.wheel_reading()
    wheel_distance = WHEEL_RADIUS_M * (reading.left_travel_rad + reading.right_travel_rad) / 2
    true_distance = robot.distance_m
    model_distance = 20 * 0.5 / ssmr.PLANT_PARAMS.c4 - 0.5 * ssmr.PLANT_PARAMS.c1 / ssmr.PLANT_PARAMS.c4**2
    assert wheel_distance == pytest.approx(model_distance, rel=0.01)  # eq. (2) alone
    assert 0.6 < true_distance / wheel_distance < 0.9  # ~25 % mean slip
    assert robot.odometry().x_m == pytest.approx(wheel_distance, rel=1e-3)


def test_odom_scale_scales_wheel_travel() -> None:
    travel = []
    for k in (1.0, 1.2):
        robot = SimulatedRobot("none", odom_scale=k, odom_noise=OdometryNoise(0, 0))
        for _ in range(400):
            robot.step(0.4, 0.0)
        travel.append(robot.wheel_reading().left_travel_rad)
    assert travel[1] / travel[0] == pytest.approx(1.2, rel=1e-9)


def test_nan_and_huge_references_never_reach_the_state() -> None:
    robot = SimulatedRobot("indoor")
    for ref in ((math.nan, 0.0), (0.0, math.inf), (50.0, -50.0)):
        for _ in range(200):
            robot.step(*ref)
    assert all(math.isfinite(v) for v in robot.state)
    assert abs(robot.state[3]) <= 2.1 and abs(robot.state[4]) <= 4.2  # the Jackal limits


def test_terrain_patch_switches_the_layers() -> None:
    tmap = TerrainMap("indoor", (TerrainPatch("wet-grass-harsh", 2.0, -5.0, 50.0, 5.0),))
    robot = SimulatedRobot(tmap, seed=2)
    names = []
    for _ in range(2400):
        robot.step(0.5, 0.0)
        names.append(robot.ground_truth().terrain)
    assert names[0] == "indoor" and names[-1] == "wet-grass-harsh"
    assert robot.slip.slip > 0.1  # relaxed towards the patch's 25 % mean
    with pytest.raises(ValueError, match="unknown terrain"):
        terrain("ice")


def test_simulated_wheels_turn_targets_into_references() -> None:
    robot = SimulatedRobot("none", odom_noise=OdometryNoise(0, 0))
    wheels = SimulatedWheels(robot)
    wheels.set_targets(*wheel_speeds_from_twist(0.4, 0.5))
    assert wheels.reference_twist() == pytest.approx((0.4, 0.5))
    for _ in range(1000):
        wheels.step(STEP_S)
    reading = wheels.read(5.0)
    vx, omega = robot.model_velocity
    assert ssmr.steady_state_reference(vx, omega, ssmr.PLANT_PARAMS) == pytest.approx((0.4, 0.5), rel=1e-3)
    assert reading.right_travel_rad > reading.left_travel_rad > 0
    wheels.set_targets(math.nan, 1.0)
    assert wheels.targets() == (0.0, 1.0)


def route_drift(terrain_name: str, seed: int) -> tuple[float, float]:
    """Odometry drift (m) and distance (m) after a 40 m route: straights, curves, spot turns."""
    robot = SimulatedRobot(terrain_name, seed)
    legs = [(0.5, 0.0, 24.0), (0.0, 0.8, 2.0), (0.5, 0.0, 16.0), (0.4, 0.4, 8.0), (0.5, 0.0, 20.0),
            (0.0, -0.8, 2.0), (0.5, 0.0, 12.0)]
    for vx, om, t in legs:
        for _ in range(round(t / STEP_S)):
            robot.step(vx, om)
    return robot.drift_m(), robot.distance_m


def test_drift_grows_with_slip_and_is_of_the_papers_order() -> None:
    drift = {}
    for name in ("indoor", "wet-grass", "wet-grass-harsh"):
        runs = [route_drift(name, seed) for seed in (1, 2)]
        drift[name] = sum(d for d, _ in runs) / len(runs)
        assert all(25 < dist < 45 for _, dist in runs)
    # the paper: 0.50 m on carpet over its routes (the calibration on its 44 m teach route is
    # tests/demo/test_teach_drift.py); wet grass drifts more, the stress test far more
    assert 0.1 < drift["indoor"] < 2.5
    assert drift["wet-grass"] > 1.2 * drift["indoor"]
    assert drift["wet-grass-harsh"] > 4 * drift["wet-grass"]


def test_world_file_terrain_patches_reach_the_plant() -> None:
    from retrace.sim.world import parse_world

    patch = {"terrain": "wet-grass", "x": [1, 3], "y": [-1, 1]}
    world = parse_world({"wall": [{"points": [[0, 0], [1, 0]]}], "terrain": {"default": "indoor", "patch": [patch]}})
    assert world.terrain.at(0.5, 0.0).name == "indoor"
    assert world.terrain.at(2.0, 0.0).name == "wet-grass"
    assert world.terrain.at(2.0, 1.5).name == "indoor"
