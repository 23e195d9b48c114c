"""Real OpenCV frame sources (image folder, video file) and frame encoding, on files made here."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from retrace import messages
from retrace.bus import keys
from retrace.camera.frames import FrameError, encode_frame, to_size
from retrace.camera.sources import CaptureSource, FolderSource, parse_source
from tests.conftest import wait_for


def _frames(n: int, w: int = 160, h: int = 120) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        img = np.full((h, w, 3), 40, np.uint8)
        cv2.rectangle(img, (10 + 12 * i, 20), (50 + 12 * i, 90), (int(rng.integers(100, 255)), 200, 80), -1)
        out.append(img)
    return out


def test_folder_source_reads_images_in_name_order_and_skips_broken_ones(tmp_path: Path) -> None:
    frames = _frames(3)
    for i, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"f{i:03d}.png"), f)
    (tmp_path / "f001b.jpg").write_bytes(b"not a jpeg")
    (tmp_path / "notes.txt").write_text("ignored")
    src = FolderSource(tmp_path)
    got = [src.grab(k) for k in range(4)]
    assert [g[1] for g in got[:3]] == [0, 1, 2]  # stamped at the grab
    assert np.array_equal(got[0][0], frames[0]) and np.array_equal(got[1][0], frames[1])
    assert np.array_equal(got[2][0], frames[2]) and got[3] is None and src.skipped == 1
    looping = FolderSource(tmp_path, loop=True)
    assert all(looping.grab(0) is not None for _ in range(7))
    (tmp_path / "empty").mkdir()
    with pytest.raises(OSError, match="no images"):
        FolderSource(tmp_path / "empty")


def test_video_source_decodes_a_real_video_file(tmp_path: Path) -> None:
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (160, 120))
    frames = _frames(5)
    for f in frames:
        writer.write(f)
    writer.release()
    src = CaptureSource(str(path))
    got = []
    while (g := src.grab(0)) is not None:
        got.append(g[0])
    src.close()
    assert len(got) == 5 and got[0].shape == (120, 160, 3)
    assert np.abs(got[2].astype(int) - frames[2]).mean() < 6  # MJPEG is lossy
    with pytest.raises(OSError):
        CaptureSource(str(tmp_path / "missing.avi"))


def test_encoding_and_area_resize() -> None:
    frame = _frames(1)[0]
    small = to_size(frame, 115, 44)
    assert small.shape == (44, 115, 3)
    grey = encode_frame(small, "mono8")
    assert len(grey) == 115 * 44
    assert len(encode_frame(small, "bgr8")) == 115 * 44 * 3
    jpeg = encode_frame(small, "jpeg")
    decoded = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (44, 115, 3) and np.abs(decoded.astype(int) - small).mean() < 8
    block = np.arange(16, dtype=np.uint8).reshape(4, 4) * 10
    assert to_size(block, 2, 2).tolist() == [[25, 45], [105, 125]]  # INTER_AREA = 2×2 box mean
    with pytest.raises(FrameError):
        encode_frame(np.zeros((4, 4), np.float32), "mono8")
    with pytest.raises(FrameError):
        encode_frame(small, "rgb16")


def test_source_specs() -> None:
    assert parse_source("sim") == ("sim", "")
    assert parse_source("device:0") == ("device", "0")
    assert parse_source("folder:/a/b:c") == ("folder", "/a/b:c")
    for bad in ("device:x", "webcam", "folder:", "sim:1"):
        with pytest.raises(ValueError):
            parse_source(bad)


def test_camera_process_serves_a_folder(processes, bus, tmp_path: Path) -> None:
    for i, f in enumerate(_frames(4)):
        cv2.imwrite(str(tmp_path / f"{i}.png"), f)
    latest = bus.latest(keys.CAMERA_IMAGE, messages.Image)
    got: list[messages.Image] = []
    cam = processes.start("camera", "--source", f"folder:{tmp_path}", "--loop", "--rate-hz", "20",
                          "--encoding", "jpeg", "--width", "80", "--height", "60")

    def take() -> bool:
        img = latest.take()
        if img is not None:
            got.append(img)
        return len(got) >= 3

    assert wait_for(take, 30), processes.log_of(cam)
    img = got[-1]
    decoded = cv2.imdecode(np.frombuffer(img.data, np.uint8), cv2.IMREAD_COLOR)
    assert img.encoding == "jpeg" and decoded.shape == (60, 80, 3) and img.frame_id == "camera"
    assert got[-1].seq > got[0].seq
