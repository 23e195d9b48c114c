"""Localiser core: Dall'Osto's worked examples, path geometry, reference sampling, state machine."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retrace.core.angles import wrap_angle
from retrace.core.localisation import LOST, REPEATING, RepeatLocaliser, TaughtPath, corrections
from retrace.core.localisation.keyframes import keyframe_due
from retrace.core.localisation.odometry_history import OdometryHistory
from retrace.core.localisation.reference import ReferenceState, advance_reference
from retrace.core.planner_config import PlannerConfig
from retrace.core.vision import offset_to_rad, patch_normalise, prepare_reference

STEP_NS = 20_000_000  # 50 Hz odometry


def test_heading_correction_worked_example() -> None:
    d_prev, d_next = offset_to_rad(3, 75, 115), offset_to_rad(5, 75, 115)
    rc = corrections.heading_correction(d_prev, d_next, 0.5, 0.5, 0.25, 0.01, 0.1, turning=False)
    assert (0.75 * d_prev + 0.25 * d_next) == pytest.approx(0.0398390, abs=1e-7)
    assert rc == pytest.approx(3.98390e-4, abs=1e-9)
    assert corrections.heading_correction(d_prev, d_next, 0.5, 0.5, 0.25, 0.01, 0.1, turning=True) == 0.0
    assert corrections.heading_correction(d_prev, d_next, 0.05, 0.09, 0.25, 0.01, 0.1, turning=False) == 0.0
    assert corrections.heading_correction(d_prev, d_next, 0.5, 0.5, 1.2, 0.01, 0.1, turning=False) == 0.0


def test_heading_innovation_removes_what_odometry_explains() -> None:
    # the robot is believed yawed 4° clockwise of keyframes yawed 0° and 2°: odometry predicts
    # offsets of +4° and +6°; images that show exactly that leave nothing to correct
    believed = math.radians(-4.0)
    prev, nxt = corrections.heading_innovations(math.radians(4.0), math.radians(6.0), believed, 0.0,
                                                math.radians(2.0))
    assert prev == pytest.approx(0.0, abs=1e-12) and nxt == pytest.approx(0.0, abs=1e-12)
    # a 1° offset more than predicted is a 1° odometry heading error, across the ±π seam too
    prev, nxt = corrections.heading_innovations(math.radians(5.0), math.radians(7.0), math.pi - 0.01,
                                                -math.pi + 0.01, 0.0)
    assert prev == pytest.approx(math.radians(5.0) - 0.02, abs=1e-9)


def test_consistent_heading_rejects_a_lone_peak_and_keeps_a_real_offset() -> None:
    gate = 6.5
    quiet = [math.radians(v) for v in (0.3, -0.2, 0.1, 0.0)]
    assert corrections.consistent_heading(math.radians(0.5), quiet, gate)
    assert not corrections.consistent_heading(math.radians(-40.0), quiet, gate)  # a false NCC peak
    offset = [math.radians(v) for v in (10.2, 9.8, 10.1)]  # a start 10° off: every frame sees it
    assert corrections.consistent_heading(math.radians(10.0), offset, gate)
    assert not corrections.consistent_heading(math.radians(10.0), [], gate)  # no history: gate about 0
    assert corrections.consistent_heading(math.radians(-40.0), quiet, 0.0)  # gate 0: everything


def test_along_path_worked_examples() -> None:
    n = 5
    rhos = {n - 2: 0.1, n - 1: 0.3, n: 0.5, n + 1: 0.2}
    pos = corrections.along_path_position(n, 20, 1, rhos, 0.5, 0.1)
    assert pos == pytest.approx(0.357143, abs=1e-6)
    assert corrections.along_path_correction(pos, 0.2, 0.01) == pytest.approx(-7.142857e-4, abs=1e-9)
    # Weights for SR = 1 are −1.5 … 1.5: all weight on n+1 gives 1.5 − (u − 0.5).
    assert corrections.along_path_position(n, 20, 1, {n + 1: 0.9}, 0.5, 0.1) == pytest.approx(1.5)
    assert corrections.along_path_position(n, 20, 1, {n - 2: 0.9}, 0.5, 0.1) == pytest.approx(-1.5)
    assert corrections.along_path_position(n, 20, 1, {n + 2: 0.9}, 0.5, 0.1) is None  # n+SR+1 is not used
    assert corrections.along_path_position(n, 20, 1, {n: 0.05}, 0.2, 0.1) is None  # nothing recognised: skip
    assert corrections.reduced_search_range(1, 20, 3) == 0 and corrections.reduced_search_range(18, 20, 3) == 1


def test_keyframe_rule_is_strict_or() -> None:
    assert keyframe_due(None, (0, 0, 0), 0.1, 5.0)
    assert not keyframe_due((0, 0, 0), (0.0999, 0, math.radians(4.9)), 0.1, 5.0)
    assert keyframe_due((0, 0, 0), (0.1001, 0, 0), 0.1, 5.0)
    assert keyframe_due((0, 0, 0), (0, 0, math.radians(5.1)), 0.1, 5.0)
    assert keyframe_due((1, 1, math.pi / 2), (1, 1.11, math.pi / 2), 0.1, 5.0)


def arc_route(radius: float = 1.0, n: int = 20) -> np.ndarray:
    a = np.linspace(0, math.pi / 2, n)
    return np.stack([radius * np.sin(a), radius * (1 - np.cos(a)), a], axis=1)


def test_path_geometry_on_an_arc() -> None:
    path = TaughtPath(arc_route(), 0.05)
    s = path.sample(7.5)
    assert s.curvature_1pm == pytest.approx(1.0, rel=0.02)
    assert math.hypot(s.x_m, s.y_m - 1.0) == pytest.approx(1.0, abs=1e-3)
    assert path.cumulative_m[-1] == pytest.approx(math.pi / 2, rel=1e-3)
    seg, u, off = path.locate((0.5, 0.05, 0.3), 0)
    nearest = np.array([0.5, 0.05 - 1.0]) / math.hypot(0.5, 0.05 - 1.0)  # on the circle about (0, 1)
    assert off < 0.1 and 0 <= u < 1 and abs(path.sample(seg + u).x_m - nearest[0]) < 0.01


def test_path_segments_are_the_hermite_curves_of_the_keyframes() -> None:
    """Each driving segment starts and ends at its keyframes, with the taught headings as its
    tangents (length = chord), as the Hermite basis h00·p0 + h10·m0 + h01·p1 + h11·m1 defines;
    a repeated query gives the same sample."""
    rng = np.random.default_rng(3)
    poses = np.cumsum(np.column_stack([rng.uniform(0.05, 0.15, 12), rng.uniform(-0.03, 0.03, 12),
                                       rng.uniform(-0.2, 0.2, 12)]), axis=0)
    path = TaughtPath(poses, 0.01)
    for i in range(len(poses) - 1):
        p0, p1 = poses[i], poses[i + 1]
        chord = math.hypot(*(p1[:2] - p0[:2]))
        for u, pose in ((0.0, p0), (1.0 - 1e-12, p1)):
            s = path.sample(i + u)
            assert (s.x_m, s.y_m) == (pytest.approx(pose[0], abs=1e-9), pytest.approx(pose[1], abs=1e-9))
            assert s.yaw_rad == pytest.approx(pose[2], abs=1e-6)
        u = 0.3
        h = (2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2)
        m0 = chord * np.array([math.cos(p0[2]), math.sin(p0[2])])
        m1 = chord * np.array([math.cos(p1[2]), math.sin(p1[2])])
        expected = h[0] * p0[:2] + h[1] * m0 + h[2] * p1[:2] + h[3] * m1
        s = path.sample(i + u)
        assert (s.x_m, s.y_m) == (pytest.approx(expected[0]), pytest.approx(expected[1]))
        assert path.sample(i + u) is path.sample(i + u)


def test_path_queries_answer_bit_for_bit_as_the_array_forms() -> None:
    """The per-odometry queries use Python scalars, not numpy ones, for speed; their results must
    be the very same floats (replay --check compares a recording bit for bit), as the numpy forms
    below give them, on driving segments and on turns on the spot, and on the chords where c·c
    rounds differently from numpy's c**2 (about one in a thousand)."""
    rng = np.random.default_rng(5)
    steps = np.column_stack([rng.uniform(0.05, 0.15, 20000), rng.uniform(-0.03, 0.03, 20000),
                             rng.uniform(-0.2, 0.2, 20000)])
    path = TaughtPath(np.vstack([turn_route(), turn_route()[-1] + np.cumsum(steps, axis=0)]), 0.05)
    rounding_differs = [i for i, c in enumerate(map(float, path.chords)) if c * c != c**2]
    assert len(rounding_differs) >= 10
    for i in sorted({*rounding_differs, *range(0, path.count - 1, 40)}):
        lam = i + float(rng.uniform(0.0, 1.0))
        x, y = path.poses[i, :2] + rng.uniform(-0.1, 0.1, 2)
        pose = (float(x), float(y), float(rng.uniform(-3, 3)))
        assert path.curvature_at(lam) == path.sample(lam).curvature_1pm
        assert path.arc_at(lam) == float(path.cumulative_m[i] + (lam - i) * path.arc_lengths[i])
        if path.turning[i]:
            span = path.yaw_spans[i]
            expected = 1.0 if abs(span) < 1e-9 else wrap_angle(pose[2] - path.poses[i, 2]) / span
        else:
            a, ab = path.poses[i, :2], path.poses[i + 1, :2] - path.poses[i, :2]
            expected = float(((pose[0] - a[0]) * ab[0] + (pose[1] - a[1]) * ab[1]) / (path.chords[i] ** 2))
        assert path.segment_progress(i, pose) == expected
        seg, u, off = path.locate(pose, i)
        a, b = path.poses[seg, :2], path.poses[seg + 1, :2]
        nearest = a + min(max(u, 0.0), 1.0) * (b - a)
        assert off == float(math.hypot(pose[0] - nearest[0], pose[1] - nearest[1]))


def turn_route() -> np.ndarray:
    straight = [(0.1 * i, 0.0, 0.0) for i in range(6)]
    turn = [(0.5, 0.0, math.radians(5 * k)) for k in range(1, 19)]  # 90° on the spot
    on = [(0.5, 0.1 * i, math.pi / 2) for i in range(1, 6)]
    return np.array(straight + turn + on)


def run_reference(path: TaughtPath, cfg: PlannerConfig, robot_follows: bool, steps: int = 2000) -> list:
    state, out, robot = ReferenceState(0.0, 0.0, 0), [], 0.0
    for k in range(1, steps):
        state, sample = advance_reference(path, state, k * STEP_NS, robot, cfg)
        out.append((state.sigma, sample))
        if robot_follows:
            robot = max(robot, state.sigma - 0.05)
    return out


def test_reference_speeds_turns_on_the_spot_and_continuity() -> None:
    cfg = PlannerConfig()
    path = TaughtPath(turn_route(), cfg.turning_distance_m)
    assert path.turning.sum() == 18
    out = run_reference(path, cfg, robot_follows=True)
    v = np.array([s.vx_mps for _, s in out])
    w = np.array([s.omega_radps for _, s in out])
    a = np.array([s.ax_mps2 for _, s in out])
    turning = np.array([path.turning[path.split(sig)[0]] and sig < path.count - 1 for sig, _ in out])
    alpha = np.array([s.alpha_radps2 for _, s in out])
    # Within the limit up to the discretisation of the last braking step (one sample).
    assert v.max() <= cfg.reference.speed_mps + 1e-9 and np.abs(a).max() <= 1.5 * cfg.reference.accel_mps2
    assert np.all(v[turning] == 0.0) and np.all(w[turning] >= 0) and np.mean(w[turning] > 0) > 0.95  # CCW, v = 0
    turn_rate, turn_accel = cfg.reference.turn_rate_radps, cfg.reference.turn_accel_radps2
    assert w.max() <= turn_rate + 1e-9 and np.abs(alpha).max() <= 1.5 * turn_accel
    # ω integrates to the taught 90° turn.
    assert np.sum(w[turning]) * STEP_NS * 1e-9 == pytest.approx(math.pi / 2, abs=0.05)
    assert np.all(np.abs(w[~turning]) < 1e-6)  # straight driving segments
    pos = np.array([(s.x_m, s.y_m) for _, s in out])
    assert np.max(np.hypot(*np.diff(pos, axis=0).T)) <= cfg.reference.speed_mps * STEP_NS * 1e-9 + 1e-3
    assert out[-1][1].vx_mps == 0.0 and out[-1][0] == pytest.approx(path.count - 1)


def test_reference_waits_for_a_robot_that_does_not_move() -> None:
    cfg = PlannerConfig()
    path = TaughtPath(np.array([(0.1 * i, 0.0, 0.0) for i in range(30)]), cfg.turning_distance_m)
    out = run_reference(path, cfg, robot_follows=False, steps=500)
    assert max(sig for sig, _ in out) * 0.1 <= cfg.reference.lookahead_m + 1e-9


def test_reference_curvature_gives_omega() -> None:
    cfg = PlannerConfig().replace(speed_mps=0.3)
    path = TaughtPath(arc_route(), cfg.turning_distance_m)
    out = run_reference(path, cfg, robot_follows=True, steps=400)
    mid = [s for sig, s in out if 5 < sig < 15 and abs(s.vx_mps - 0.3) < 1e-9]
    assert mid and all(s.omega_radps == pytest.approx(0.3, rel=0.05) for s in mid)
    assert all(abs(s.alpha_radps2) < 1.0 for _, s in out)


def test_retreat_goes_back_along_driving_segments_and_stops_at_turns() -> None:
    path = TaughtPath(turn_route(), PlannerConfig().turning_distance_m)  # 0.1 m keyframes, a turn at 5…23
    assert path.retreat(3.5, 0.2) == pytest.approx(1.5)  # across two keyframes
    assert path.retreat(0.3, 0.2) == 0.0  # not before the start
    assert path.retreat(10.0, 0.2) == 10.0  # in the turn on the spot: not at all
    assert path.turning[22] and not path.turning[23]  # the turn ends at keyframe 23
    assert path.retreat(26.5, 0.1) == pytest.approx(25.5)
    assert path.retreat(26.5, 1.0) == 23.0  # and is not entered from the straight after it
    assert path.retreat(23.0, 0.2) == 23.0
    assert path.retreat(2.0, 0.0) == 2.0


def test_a_belief_that_jitters_does_not_push_the_reference_ahead_of_the_robot() -> None:
    """A robot that tracks its reference exactly while its believed position jitters by ±1 cm (image
    corrections): with the reference held at the robot it runs ahead by more than a step's travel
    on average; with the trail it is as often behind as ahead."""
    path = TaughtPath(np.array([(0.1 * i, 0.0, 0.0) for i in range(400)]), 0.05)
    rng = np.random.default_rng(3)
    jitter = rng.uniform(-0.1, 0.1, 1500)  # keyframes of 0.1 m: ±1 cm

    def mean_lead_m(cfg: PlannerConfig) -> tuple[float, float]:
        state, leads = ReferenceState(0.0, 0.0, 0), []
        for k in range(1, len(jitter)):
            robot = state.sigma + state.speed_mps * STEP_NS * 1e-9 / 0.1 + jitter[k]
            state, _ = advance_reference(path, state, k * STEP_NS, robot, cfg)
            if k > 100:  # cruising
                leads.append((state.sigma - robot) * 0.1)
        return float(np.mean(leads)), float(np.min(leads))

    trail = PlannerConfig().replace(speed_mps=0.35)
    held = trail.replace(reference_trail_m=0.0)
    lead, lowest = mean_lead_m(trail)
    assert abs(lead) < 0.001 and lowest >= -trail.reference.trail_m - 1e-9
    lead_held, lowest_held = mean_lead_m(held)
    assert lead_held > 0.005 and lowest_held >= 0.0


# ----------------------------------------------------------------------- state machine
def textured_route(n: int = 20) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    rng = np.random.default_rng(9)
    images = [patch_normalise(rng.integers(0, 256, (44, 115)).astype(np.uint8)) for _ in range(n)]
    poses = np.array([(0.1 * i, 0.0, 0.0) for i in range(n)])
    return poses, np.stack(images), images


def make_localiser(**kw: object) -> tuple[RepeatLocaliser, list[np.ndarray]]:
    poses, stack, images = textured_route()
    cfg = PlannerConfig().replace(**kw)
    return RepeatLocaliser(poses, prepare_reference(stack, cfg.image.search_range_px), cfg), images


def test_global_localisation_starts_at_the_matching_keyframe() -> None:
    loc, images = make_localiser()
    assert loc.on_odometry(STEP_NS, (5.0, 2.0, 1.0)).stop  # idle: stop at the current pose
    loc.on_image(STEP_NS + 1, images[12])
    assert loc.state == REPEATING and loc.segment in (11, 12)
    ref = loc.on_odometry(2 * STEP_NS, (5.0, 2.0, 1.0))
    assert not ref.stop and math.hypot(ref.x_m - 5.0, ref.y_m - 2.0) < 0.2  # in the odometry frame
    assert loc.pop_changes()[0].state == REPEATING


def test_garbage_images_lead_to_lost_and_stop() -> None:
    loc, images = make_localiser(lost_after_s=1.0)
    loc.on_odometry(STEP_NS, (0.0, 0.0, 0.0))
    loc.on_image(STEP_NS + 1, images[0])
    rng = np.random.default_rng(1)
    t = STEP_NS
    for k in range(200):
        t += STEP_NS
        ref = loc.on_odometry(t, (0.0, 0.0, 0.0))
        if k % 4 == 0:
            loc.on_image(t + 1, patch_normalise(rng.integers(0, 256, (44, 115)).astype(np.uint8)))
    assert loc.state == LOST and "do not match" in loc.reason and ref.stop and ref.vx_mps == 0.0
    # Matching images again: back to repeating only after recover_frames good frames in a row.
    states = []
    for _k in range(loc.config.states.recover_frames + 1):
        t += STEP_NS
        loc.on_odometry(t, (0.0, 0.0, 0.0))
        loc.on_image(t + 1, images[0])
        states.append(loc.state)
    assert states[: loc.config.states.recover_frames - 1] == [LOST] * (loc.config.states.recover_frames - 1)
    assert states[-1] == REPEATING and not loc.on_odometry(t + STEP_NS, (0.0, 0.0, 0.0)).stop


def test_camera_stop_and_off_path_and_bad_input() -> None:
    loc, images = make_localiser(camera_timeout_s=0.5)
    loc.on_odometry(STEP_NS, (0.0, 0.0, 0.0))
    loc.on_image(STEP_NS + 1, images[0])
    assert loc.on_odometry(STEP_NS, (0.0, 0.0, 0.0)) is None  # same stamp: out of order
    assert loc.on_odometry(2 * STEP_NS, (50.0, 0.0, 0.0)) is None  # a jump no robot makes
    assert loc.on_odometry(3 * STEP_NS, (float("nan"), 0.0, 0.0)) is None
    assert loc.on_image(STEP_NS, images[1]) is None  # frame older than the last
    assert loc.on_image(4 * STEP_NS, np.zeros((40, 115))) is None  # wrong size
    assert loc.rejected["odometry_out_of_order"] == 1 and loc.rejected["image_bad_shape"] == 1
    t = 3 * STEP_NS
    while loc.state == REPEATING and t < 100 * STEP_NS:
        t += STEP_NS
        loc.on_odometry(t, (0.0, 0.0, 0.0))
    assert loc.state == LOST and "camera stopped" in loc.reason
    loc2, images2 = make_localiser()
    loc2.on_odometry(STEP_NS, (0.0, 0.0, 0.0))
    loc2.on_image(STEP_NS + 1, images2[0])
    y, t = 0.0, STEP_NS
    while loc2.state == REPEATING and y < 3.0:
        t, y = t + STEP_NS, y + 0.02
        loc2.on_odometry(t, (0.0, y, 0.0))
        loc2.on_image(t + 1, images2[0])
    assert loc2.state == LOST and "off the route" in loc2.reason


def test_same_inputs_give_the_same_outputs() -> None:
    def run() -> list[tuple[float, ...]]:
        loc, images = make_localiser()
        out = []
        for k in range(1, 300):
            ref = loc.on_odometry(k * STEP_NS, (0.004 * k, 0.0, 0.0))
            if k % 3 == 0:
                loc.on_image(k * STEP_NS + 1, np.roll(images[min(19, k // 25)], 2, axis=1))
            out.append((ref.x_m, ref.y_m, ref.yaw_rad, ref.vx_mps, ref.omega_radps, ref.progress))
        return out

    assert run() == run()


def test_loop_route_wraps_to_the_start_instead_of_finishing() -> None:
    angles = np.linspace(0.0, 2 * math.pi, 41)[:-1]
    poses = np.stack([np.sin(angles), 1 - np.cos(angles), angles], axis=1)  # a 1 m circle, CCW
    rng = np.random.default_rng(4)
    images = np.stack([patch_normalise(rng.integers(0, 256, (44, 115)).astype(np.uint8)) for _ in poses])
    cfg = PlannerConfig().replace(loop=True, global_localisation=False, path_gain=0.0, heading_gain=0.0,
                                  relocalisation_gain=0.0, lost_after_s=1e3)
    loc = RepeatLocaliser(poses, prepare_reference(images, cfg.image.search_range_px), cfg)
    loc.on_odometry(STEP_NS, (0.0, 0.0, 0.0))
    loc.on_image(STEP_NS + 1, images[0])
    segments, t = [], STEP_NS
    for k in range(1, 1500):  # drive 1.4 turns at 0.3 m/s
        t += STEP_NS
        a = 0.006 * k
        loc.on_odometry(t, (math.sin(a), 1 - math.cos(a), a))
        if k % 5 == 0:
            loc.on_image(t + 1, images[0])
        segments.append(loc.segment)
    assert loc.state == REPEATING
    wraps = [i for i in range(1, len(segments)) if segments[i] < segments[i - 1] - 30]
    assert len(wraps) == 1 and max(segments) >= 37  # went round once and started again
    assert 14 <= segments[-1] <= 20  # 0.43 of a turn into the second lap (40 segments a lap)


def test_gains_per_second_scale_with_the_frame_interval() -> None:
    def first_heading_correction(**kw: object) -> float:
        loc, images = make_localiser(global_localisation=False, **kw)
        loc.on_odometry(STEP_NS, (0.0, 0.0, 0.0))
        loc.on_image(STEP_NS + 1, images[0])
        t = STEP_NS + 1
        for _frame in range(3):
            loc.on_odometry(t + 10, (0.0, 0.0, 0.0))  # at keyframe 0: u = 0, Δθ = δ_0
            t += 66_666_667  # 15 Hz camera
            result = loc.on_image(t, np.roll(images[0], -3, axis=1))  # content moved left: steer left
        assert result is not None
        return result.heading_correction_rad

    # raw offsets: with the innovation each correction shrinks the next frame's Δθ
    per_frame = first_heading_correction(heading_innovation=False)
    per_second = first_heading_correction(heading_innovation=False, gain_rate_hz=30.0)
    assert per_frame > 0 and per_second == pytest.approx(2 * per_frame, rel=0.02)


def test_a_false_match_does_not_turn_the_path() -> None:
    """Frames that match with the expected offset keep the belief; one frame whose best match is
    40 px off (a passer-by) is counted and ignored with the gate, and turns the path without it."""
    def run(gate_deg: float) -> tuple[float, RepeatLocaliser]:
        loc, images = make_localiser(global_localisation=False, heading_gate_deg=gate_deg)
        t = STEP_NS
        loc.on_odometry(t, (0.0, 0.0, 0.0))
        loc.on_image(t + 1, images[0])
        for _ in range(5):
            t += 66_666_667
            loc.on_odometry(t, (0.0, 0.0, 0.0))
            loc.on_image(t + 1, images[0])
        t += 66_666_667
        loc.on_odometry(t, (0.0, 0.0, 0.0))
        result = loc.on_image(t + 1, np.roll(images[0], -40, axis=1))
        assert result is not None
        return result.heading_correction_rad, loc

    gated, loc = run(6.5)
    assert gated == 0.0 and loc.rejected["heading_outside_gate"] == 1
    ungated, loc = run(0.0)
    assert abs(ungated) > 0.01 and loc.rejected["heading_outside_gate"] == 0


def test_a_frame_that_barely_matches_does_not_correct() -> None:
    """A view mostly blocked (a person in front of the camera at the route's end) still correlates
    above ρ̄ = 0.1 but below the lost threshold: it must not turn or slide the path, while the
    public code's rule (no minimum) uses it."""
    def run(minimum: float) -> tuple[float, float, RepeatLocaliser]:
        loc, images = make_localiser(global_localisation=False, correction_min_correlation=minimum)
        loc.on_odometry(STEP_NS, (0.0, 0.0, 0.0))
        loc.on_image(STEP_NS + 1, images[0])
        loc.on_odometry(2 * STEP_NS, (0.0, 0.0, 0.0))  # at keyframe 0: Δθ is its offset alone
        noise = np.random.default_rng(3).standard_normal(images[0].shape)
        blocked = 0.17 * np.roll(images[0], 5, axis=1) + noise
        result = loc.on_image(2 * STEP_NS + 1, patch_normalise(blocked))
        assert result is not None
        return max(result.correlations), result.heading_correction_rad, loc

    best, heading, loc = run(PlannerConfig().corrections.min_correlation)
    assert PlannerConfig().states.lost_correlation > best > PlannerConfig().image.correlation_threshold
    assert heading == 0.0 and loc.rejected["correction_weak_match"] == 1
    _, heading, loc = run(0.0)
    assert heading != 0.0 and loc.rejected["correction_weak_match"] == 0


def test_a_turn_that_reverses_is_two_turns_for_the_reference() -> None:
    """Keyframes turning −30° then +30° in place: the remaining angle counts to the reversal, so
    the reference brakes to a stand-still there instead of flipping ω at full rate."""
    yaws = [0.0, *np.radians([-5, -10, -15, -20, -25, -30, -25, -20, -15, -10, -5, 0])]
    poses = np.array([[0.0, 0.0, y] for y in yaws] + [[0.1, 0.0, 0.0], [0.2, 0.0, 0.0]])
    path = TaughtPath(poses, 0.05)
    assert path.turn_remaining_rad(0.0) == pytest.approx(math.radians(30.0), abs=1e-9)
    assert path.turn_remaining_rad(3.5) == pytest.approx(math.radians(12.5), abs=1e-9)
    assert path.turn_remaining_rad(6.0) == pytest.approx(math.radians(30.0), abs=1e-9)  # the way back
    assert path.turn_remaining_rad(12.5) == 0.0  # driving
    cfg = PlannerConfig()
    state, omegas, t = ReferenceState(0.0, 0.0, 0), [], 0
    for _ in range(400):
        t += STEP_NS
        state, sample = advance_reference(path, state, t, state.sigma, cfg)
        omegas.append(sample.omega_radps)
    omegas = np.array(omegas)
    flip = int(np.flatnonzero(omegas > 0)[0])
    assert omegas[:flip].min() == pytest.approx(-cfg.reference.turn_rate_radps, abs=1e-6)  # the turn reaches its rate
    assert abs(omegas[flip - 1]) < 0.1 and omegas[flip] < 0.1  # and slows to ~0 where it reverses


def test_a_late_frame_is_judged_where_the_robot_was_when_it_was_taken() -> None:
    """A frame that reaches the planner after three newer odometry messages (the robot turning
    0.24 rad meanwhile) corrects exactly as it would have on time; judged against the newest
    odometry, its heading innovation takes the turn made since for an error."""
    frame_ns = 4 * STEP_NS
    odometry = [(3 * STEP_NS, (0.045, 0.0, 0.0)), (frame_ns, (0.05, 0.0, 0.0)), (5 * STEP_NS, (0.055, 0.0, 0.08)),
                (6 * STEP_NS, (0.06, 0.0, 0.16)), (7 * STEP_NS, (0.065, 0.0, 0.24))]

    def correction(late: bool, at_capture: bool) -> tuple[float, float, RepeatLocaliser]:
        loc, images = make_localiser(global_localisation=False, heading_gate_deg=0.0,
                                     image_pose_at_capture=at_capture)
        loc.on_odometry(STEP_NS, (0.0, 0.0, 0.0))
        loc.on_image(STEP_NS + 1, images[0])  # repeating from keyframe 0
        frame = np.roll(images[0], -3, axis=1)
        result = None
        for stamp_ns, pose in odometry:
            if not late and stamp_ns > frame_ns and result is None:
                result = loc.on_image(frame_ns, frame)
            loc.on_odometry(stamp_ns, pose)
        if late:
            result = loc.on_image(frame_ns, frame)
        assert result is not None
        return result.heading_correction_rad, result.along_path_correction_m, loc

    on_time = correction(late=False, at_capture=True)
    late = correction(late=True, at_capture=True)
    assert on_time[0] != 0.0
    assert late[:2] == pytest.approx(on_time[:2], abs=1e-12)
    assert late[2].capture_lag_s == pytest.approx(3 * STEP_NS * 1e-9)  # the newest odometry was 60 ms newer
    late_newest = correction(late=True, at_capture=False)  # the public code's pairing
    gain = PlannerConfig().corrections.heading_gain
    assert late_newest[0] - on_time[0] == pytest.approx(gain * 0.24, rel=0.05)  # the 0.24 rad turned since


def test_odometry_at_a_stamp_is_interpolated_and_clamped() -> None:
    history = OdometryHistory(length=3)
    assert history.pose_at(0) is None
    history.append(STEP_NS, (0.0, 0.0, 3.1), tag=4)
    history.append(2 * STEP_NS, (0.02, -0.04, -3.1), tag=5)  # across ±π
    assert not history.append(2 * STEP_NS, (9.0, 9.0, 0.0))  # not newer: not kept
    at = history.pose_at(STEP_NS + STEP_NS // 4)
    assert at is not None and at.found == "interpolated" and at.tag == 5
    assert at.pose[:2] == pytest.approx((0.005, -0.01))
    assert at.pose[2] == pytest.approx(3.1 + 0.25 * (2 * math.pi - 6.2))  # the short way round
    newest = history.pose_at(3 * STEP_NS)  # newer than all: the newest, not extrapolated
    assert newest is not None and (newest.pose, newest.found) == ((0.02, -0.04, -3.1), "newest")
    exact = history.pose_at(STEP_NS)
    assert exact is not None and exact.pose == pytest.approx((0.0, 0.0, 3.1)) and exact.found == "interpolated"
    history.append(3 * STEP_NS, (0.03, 0.0, 0.0))
    history.append(4 * STEP_NS, (0.04, 0.0, 0.0))  # the first message falls out
    oldest = history.pose_at(STEP_NS)
    assert oldest is not None and (oldest.pose, oldest.found) == ((0.02, -0.04, -3.1), "oldest") and len(history) == 3
