"""The built-in route plans and the scripted teach driver, in-process (no processes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retrace.sim.renderer import cast_rays
from retrace.sim.robot import SimulatedRobot
from retrace.sim.route_plan import Segment, builtin_route, expand, load_route_plan, short_route
from retrace.sim.scripted_drive import FollowerState, teach_command
from retrace.sim.world import load_world

ROBOT_CLEARANCE_M = 0.35  # the Jackal's half-diagonal (0.508 × 0.430 m) plus a margin


def test_builtin_route_is_40_m_with_curves_and_turns_on_the_spot() -> None:
    plan = builtin_route()
    assert plan.length_m >= 40.0
    kinds = {s.kind for s in plan.segments}
    assert kinds == {"straight", "arc", "turn"}


@pytest.mark.parametrize("plan", [builtin_route(), short_route()], ids=["builtin", "short"])
def test_route_keeps_clear_of_the_default_world(plan) -> None:
    world = load_world()
    path = expand(plan, step_m=0.1)
    angles = np.linspace(-math.pi, math.pi, 72, endpoint=False)
    for x, y in zip(path.x_m, path.y_m, strict=True):
        t, _, _ = cast_rays((x, y), angles, world.seg_a, world.seg_b)
        assert t.min() > ROBOT_CLEARANCE_M, (x, y)


def test_expand_geometry() -> None:
    from retrace.sim.route_plan import RoutePlan

    plan = RoutePlan(0.0, 0.0, 0.0, (Segment("straight", length_m=1.0), Segment("arc", radius_m=1.0, angle_deg=90),
                                     Segment("turn", angle_deg=-90)))
    path = expand(plan)
    assert path.x_m[-1] == pytest.approx(2.0, abs=1e-9)
    assert path.y_m[-1] == pytest.approx(1.0, abs=1e-9)
    assert path.yaw_rad[-1] == pytest.approx(0.0, abs=1e-9)
    assert path.turning[-1] and not path.turning[1]


def test_bad_segments_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="kind"):
        Segment("hop")
    with pytest.raises(ValueError, match="radius"):
        Segment("arc", angle_deg=10)
    bad = tmp_path / "plan.toml"
    bad.write_text("start = [0, 0]\n")
    with pytest.raises(ValueError, match="not a route plan"):
        load_route_plan(bad)
    good = tmp_path / "good.toml"
    good.write_text('start = [1, 2, 90]\n[[segment]]\nkind = "straight"\nlength_m = 2\n')
    assert load_route_plan(good).start_yaw_rad == pytest.approx(math.pi / 2)


def test_scripted_driver_follows_the_short_route_on_carpet() -> None:
    plan = short_route()
    path = expand(plan)
    robot = SimulatedRobot("indoor", 3, start_pose=(plan.start_x_m, plan.start_y_m, plan.start_yaw_rad))
    state, t, command, worst, lowest_yaw = FollowerState(), 0.0, (0.0, 0.0), 0.0, 0.0
    while not state.done and t < 120:
        if round(t / 0.005) % 4 == 0:  # 50 Hz commands, 200 Hz plant
            g = robot.ground_truth()
            vx, omega, state = teach_command(path, state, g.x_m, g.y_m, g.yaw_rad)
            command = (vx, omega)
            worst = max(worst, float(np.min(np.hypot(path.x_m - g.x_m, path.y_m - g.y_m))))
            lowest_yaw = min(lowest_yaw, g.yaw_rad)
        robot.step(*command)
        t += 0.005
    g = robot.ground_truth()
    assert state.done
    assert math.hypot(g.x_m - path.x_m[-1], g.y_m - path.y_m[-1]) < 0.08
    assert abs(math.remainder(g.yaw_rad - path.yaw_rad[-1], math.tau)) < math.radians(5.0)  # no swing at the end
    assert worst < 0.08
    # the −45° and +45° turns on the spot are two turns, not one of 0° (the plan keeps them apart)
    assert lowest_yaw < math.radians(-44.0)
    turns = path.segment[path.turning]
    assert len(set(turns.tolist())) == 2
