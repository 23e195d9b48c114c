"""Planner config (Table 1 defaults, TOML, CLI) and the route format (crash safety, validation)."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from retrace.core.planner_config import ConfigError, PlannerConfig, from_mapping
from retrace.route import RouteError, RouteWriter, load_route
from retrace.route.bank import prepare_route
from retrace.route.info import draw, summarise
from retrace.route.settings import add_config_arguments, config_from_args, load_toml

ROOT = Path(__file__).resolve().parents[2]


def test_defaults_are_table_1_but_the_corrections() -> None:
    c = PlannerConfig()
    assert (c.image.width_px, c.image.height_px, c.image.patch_size_px, c.image.search_range_px) == (115, 44, 9, 75)
    assert (c.image.correlation_threshold, c.image.fov_deg) == (0.1, 75.0)
    assert (c.teach.keyframe_distance_m, c.teach.keyframe_angle_deg) == (0.1, 5.0)
    assert (c.corrections.path_gain, c.search.neighbours, c.reference.speed_mps) == (0.01, 3, 0.35)
    corrections = c.corrections
    assert (corrections.heading_gain, corrections.heading_innovation, corrections.heading_gate_deg) == (0.1, True, 6.5)
    paper = PlannerConfig.paper().corrections
    assert (paper.path_gain, paper.heading_gain, paper.heading_innovation, paper.heading_gate_deg) == (
        0.01, 0.01, False, 0.0)
    assert (corrections.min_correlation, paper.min_correlation) == (c.states.lost_correlation, 0.0)
    assert (corrections.image_pose_at_capture, paper.image_pose_at_capture) == (True, False)
    assert not c.offset_filter.enabled and not PlannerConfig.paper().offset_filter.enabled  # opt-in: measured in README
    assert PlannerConfig.paper().replace(heading_gain=0.1, heading_innovation=True, heading_gate_deg=6.5,
                                         correction_min_correlation=c.states.lost_correlation,
                                         image_pose_at_capture=True) == c


def test_the_flat_keys_keep_their_order_and_round_trip() -> None:
    """Routes and planner/setup store the flat keys in this order: a route taught now has the
    manifest bytes (and so the digest) one taught before the grouping had."""
    before_grouping = (
        "image_width_px", "image_height_px", "patch_size_px", "search_range_px", "correlation_threshold", "fov_deg",
        "crop_top", "crop_bottom", "keyframe_distance_m", "keyframe_angle_deg", "path_gain", "heading_gain",
        "heading_innovation", "heading_gate_deg", "image_pose_at_capture", "correction_min_correlation",
        "offset_filter", "scene_depth_m", "image_noise_deg", "skid_m_per_rt_s", "heading_drift_deg_per_rt_m",
        "turn_drift_per_rt_rad", "initial_offset_m", "initial_heading_deg", "reorder_window_s",
        "max_waiting_frames", "gain_rate_hz", "search_neighbours", "turning_ratio", "sequence_frames",
        "relocalisation_gain", "relocalisation_margin", "speed_mps", "turn_rate_radps", "turn_accel_radps2",
        "accel_mps2", "creep_speed_mps", "lookahead_m", "lookahead_rad", "reference_trail_m", "max_omega_radps",
        "global_localisation", "min_init_correlation", "loop", "lost_correlation", "lost_after_s", "recover_frames",
        "camera_timeout_s", "max_path_deviation_m", "max_odometry_speed_mps", "finish_tolerance_m"
    )
    flat = PlannerConfig().to_dict()
    assert tuple(flat) == (*before_grouping, "near_band_rows", "near_depth_m", "near_noise_deg")  # added last
    changed = PlannerConfig().replace(offset_filter=True, search_neighbours=4, reference_trail_m=0.0)
    assert (changed.offset_filter.enabled, changed.search.neighbours, changed.reference.trail_m) == (True, 4, 0.0)
    assert from_mapping(changed.to_dict()) == changed


def test_paper_flag_starts_from_table_1() -> None:
    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    config = config_from_args(parser.parse_args(["--paper", "--set", "search_neighbours=2"]))
    assert config == PlannerConfig.paper().replace(search_neighbours=2)


def test_toml_then_cli_overrides(tmp_path: Path) -> None:
    toml = tmp_path / "p.toml"
    toml.write_text("[planner]\nheading_gain = 0.005\nsearch_neighbours = 2\nspeed_mps = 0.5\n")
    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    args = parser.parse_args(["--config", str(toml), "--set", "search_neighbours=4", "--speed", "0.6",
                              "--set", "loop=true"])
    c = config_from_args(args)
    assert (c.corrections.heading_gain, c.search.neighbours, c.reference.speed_mps, c.states.loop) == (
        0.005, 4, 0.6, True)
    assert load_toml(toml).reference.speed_mps == 0.5


@pytest.mark.parametrize("item", ["nonsense=1", "search_neighbours=two", "speed_mps=-1", "patch_size_px=8",
                                  "loop=maybe", "no_equals_sign", "scene_depth_m=0", "skid_m_per_rt_s=-0.1",
                                  "near_band_rows=-1", "near_depth_m=0"])
def test_bad_overrides_are_clear_errors(item: str) -> None:
    parser = argparse.ArgumentParser()
    add_config_arguments(parser)
    with pytest.raises(ConfigError):
        config_from_args(parser.parse_args(["--set", item]))


def frame(i: int) -> np.ndarray:
    rng = np.random.default_rng(i)
    return rng.integers(0, 256, (60, 80, 3)).astype(np.uint8)


def write_route(path: Path, n: int = 6) -> None:
    with RouteWriter(path, PlannerConfig().replace(keyframe_distance_m=0.2)) as w:
        for i in range(n):
            w.append(i * 10**8, (0.2 * i, 0.01 * i, 0.02 * i), frame(i))


def test_route_round_trip_records_parameters(tmp_path: Path) -> None:
    write_route(tmp_path / "r")
    route = load_route(tmp_path / "r")
    assert len(route.keyframes) == 6 and route.warnings == []
    assert route.config.teach.keyframe_distance_m == 0.2
    assert np.allclose(route.poses[3], (0.6, 0.03, 0.06))
    assert np.array_equal(route.read_image(route.keyframes[2]), frame(2))
    _poses, bank, _near = prepare_route(route, route.config)
    assert len(bank) == 6 and bank.width == 115
    with pytest.raises(RouteError, match="image parameters"):
        prepare_route(route, route.config.replace(crop_top=0.2))
    _poses, bank, near = prepare_route(route, route.config.replace(near_band_rows=14))
    assert near is not None and (len(near), near.height, near.width) == (6, 14, 115) and bank.height == 44
    assert prepare_route(route, route.config)[2] is None
    with pytest.raises(RouteError, match="near_band_rows 44 must be below the image's 44 rows"):
        prepare_route(route, route.config.replace(near_band_rows=44))


def test_existing_route_is_not_overwritten(tmp_path: Path) -> None:
    write_route(tmp_path / "r")
    with pytest.raises(RouteError, match="already exists"):
        RouteWriter(tmp_path / "r", PlannerConfig())


def test_torn_last_line_is_ignored_with_a_warning(tmp_path: Path) -> None:
    write_route(tmp_path / "r")
    index = tmp_path / "r" / "keyframes.jsonl"
    index.write_bytes(index.read_bytes() + b'{"index": 6, "stamp_ns": 6000, "x_m": 1.')
    route = load_route(tmp_path / "r")
    assert len(route.keyframes) == 6 and "truncated" in route.warnings[0]


@pytest.mark.parametrize("damage, message", [
    ("manifest_missing", "not a retrace route"),
    ("manifest_foreign", "not a retrace route"),
    ("manifest_garbage", "unreadable manifest"),
    ("version", "format version"),
    ("middle_line", "not JSON"),
    ("out_of_order", "out of order"),
    ("nan_pose", "not a finite number"),
    ("image_missing", "missing"),
    ("escape_path", "not inside"),
])
def test_corrupt_routes_are_clear_errors(tmp_path: Path, damage: str, message: str) -> None:
    root = tmp_path / "r"
    write_route(root)
    manifest, index = root / "manifest.json", root / "keyframes.jsonl"
    lines = index.read_text().splitlines()
    if damage == "manifest_missing":
        manifest.unlink()
    elif damage == "manifest_foreign":
        manifest.write_text(json.dumps({"format": "teach-repeat-qvpr", "version": 1}))
    elif damage == "manifest_garbage":
        manifest.write_bytes(b"\x00\xff{")
    elif damage == "version":
        manifest.write_text(manifest.read_text().replace('"version": 1', '"version": 99'))
    elif damage == "middle_line":
        lines[2] = lines[2][:20]
    elif damage == "out_of_order":
        lines[2], lines[3] = lines[3], lines[2]
    elif damage == "nan_pose":
        lines[1] = lines[1].replace('"x_m": 0.2', '"x_m": NaN')
    elif damage == "image_missing":
        (root / "images" / "000004.png").unlink()
    elif damage == "escape_path":
        lines[1] = lines[1].replace("images/000001.png", "../../etc/passwd")
    index.write_text("\n".join(lines) + "\n")
    with pytest.raises(RouteError, match=message):
        load_route(root)


def test_corrupt_image_is_detected_by_checksum(tmp_path: Path) -> None:
    write_route(tmp_path / "r")
    png = tmp_path / "r" / "images" / "000003.png"
    data = bytearray(png.read_bytes())
    data[len(data) // 2] ^= 0xFF
    png.write_bytes(bytes(data))
    route = load_route(tmp_path / "r")
    with pytest.raises(RouteError, match="corrupt"):
        route.images()


def test_route_info_summary_png_and_cli(tmp_path: Path) -> None:
    write_route(tmp_path / "r")
    s = summarise(load_route(tmp_path / "r"))
    assert s["keyframes"] == 6 and s["length_m"] == pytest.approx(1.0, abs=0.01)
    out = draw(load_route(tmp_path / "r"), tmp_path / "r.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cli = subprocess.run([sys.executable, "-m", "retrace", "route", "info", str(tmp_path / "r"), "--json",
                          "--png", str(tmp_path / "cli.png")], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert cli.returncode == 0, cli.stderr
    assert json.loads(cli.stdout)["keyframes"] == 6 and (tmp_path / "cli.png").stat().st_size > 1000
    (tmp_path / "r" / "manifest.json").unlink()
    bad = subprocess.run([sys.executable, "-m", "retrace", "route", "info", str(tmp_path / "r")],
                         capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert bad.returncode == 1 and "not a retrace route" in bad.stderr and "Traceback" not in bad.stderr
