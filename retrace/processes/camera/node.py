"""``retrace camera``: publishes ``camera/image`` at ``--rate-hz`` of the process clock.

Sources: ``sim`` renders the world (``--world``) from the newest ``sim/ground_truth`` as the
Jackal's camera would see it (75° HFOV, 4× supersampled, area-reduced; ``--appearance-seed``
changes lighting, noise and passers-by for a repeat run) and stamps each image with the ground
truth's stamp — run it with ``--sim-time`` so it ticks on the simulator's clock. ``device:N``,
``video:PATH`` and ``folder:PATH`` read real frames through OpenCV, resized by area to the
output size. A frame that cannot be produced or encoded is counted and skipped.
``--crop-top``, ``--crop-bottom`` and ``--fov-deg`` tell the planner which band of the frames to
compare and the camera's field of view: they go with every frame, and teach stores them in the
route, so repeat treats the frames exactly as teach did.
``--latency-ms`` is the camera's capture-to-read delay: real frames are stamped that much before
they are read; simulated ones are held that long before they are published (see ``latency``).

The simulated camera takes its frames at fixed sim times (``retrace.sim.schedule``: every
1/``--rate-hz`` s, on the simulator's ground-truth stamps) from the ground truth of exactly that
time, and tells a lockstep simulator (``sim/pace``) to hold there until the frame is out: its
frames are the same whatever the machine's load.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

import numpy as np

from retrace import messages
from retrace.bus import keys
from retrace.camera.frames import FrameError, encode_frame, to_size
from retrace.camera.latency import MAX_LATENCY_MS, FrameDelay
from retrace.camera.sources import CaptureSource, FolderSource, FrameSource, SimSource, parse_source
from retrace.core.planner_config import CameraSettings, ConfigError
from retrace.runtime.arguments import ArgumentParser, float_in, int_in, positive_float, positive_int
from retrace.runtime.help_text import plain
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec, When
from retrace.runtime.pace import PaceReporter
from retrace.runtime.process import add_process_arguments
from retrace.sim.appearance import Appearance
from retrace.sim.renderer import CameraParams
from retrace.sim.schedule import GROUND_TRUTH_PERIOD_NS, first_frame_index, frame_time_ns
from retrace.sim.world import WorldError, load_world

#: Largest --latency-ms accepted (a camera slower than this is broken, not late).


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the camera process."""
    parser = ArgumentParser(prog="retrace camera", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--source", default="sim", help="sim, device:N, folder:PATH or video:PATH (default sim)")
    parser.add_argument("--width", type=positive_int, default=115, help="output width in px (default 115)")
    parser.add_argument("--height", type=positive_int, default=44, help="output height in px (default 44)")
    parser.add_argument("--rate-hz", type=positive_float, default=10.0,
                        help="frames per second of the clock (default 10)")
    parser.add_argument("--encoding", choices=["mono8", "bgr8", "jpeg"], default="mono8")
    parser.add_argument("--jpeg-quality", type=int_in(1, 100), default=90)
    parser.add_argument("--loop", action="store_true", help="folder/video: start again at the end")
    settings = parser.add_argument_group("what the planner should use of the frames (sent with each frame, "
                                         "stored with a taught route)")
    settings.add_argument("--crop-top", type=float, default=0.0, metavar="FRACTION",
                          help="fraction of the rows to drop at the top, e.g. 0.4 for a fisheye's ceiling (default 0)")
    settings.add_argument("--crop-bottom", type=float, default=0.0, metavar="FRACTION",
                          help="fraction of the rows to drop at the bottom (default 0)")
    settings.add_argument("--fov-deg", type=float, default=None, metavar="DEGREES",
                          help="horizontal field of view (default: 75 for the simulated camera; not sent otherwise, "
                               "and the planner's fov_deg stands)")
    parser.add_argument("--latency-ms", type=float_in(0.0, MAX_LATENCY_MS, "ms"), default=0.0,
                        help="capture-to-read delay of the camera: real frames are stamped this much before "
                             "they are read, simulated ones published this much after their pose (default 0)")
    sim = parser.add_argument_group("sim source")
    sim.add_argument("--world", default=None, metavar="FILE", help="world TOML file (default: built-in)")
    sim.add_argument("--appearance-seed", type=int, default=None,
                     help="appearance change of this run (lighting, noise, passers-by); default: none")
    sim.add_argument("--oversample", type=positive_int, default=4, help="supersampling factor (default 4)")
    sim.add_argument("--projection", choices=["equal-angle", "pinhole"], default="equal-angle")
    add_process_arguments(parser, default_name="camera")
    return parser


SPEC = NodeSpec(
    name="camera", parser=build_parser, paced=True,
    about="camera frames: rendered from the simulator's ground truth, or from a device, a video or a folder",
    inputs=(InputSpec(keys.SIM_GROUND_TRUTH, messages.GroundTruth, "the pose a simulated frame shows", latest=True,
                      when=When("with --source sim", lambda args: args.source == "sim")),),
    outputs=(OutputSpec(keys.CAMERA_IMAGE, messages.Image, "--rate-hz (default 10 Hz)",
                        "frames with the camera's crop band and field of view"),),
)


def _make_source(args: argparse.Namespace, runtime: Node) -> FrameSource:
    kind, arg = parse_source(args.source)
    if kind == "sim":
        world = load_world(args.world)
        camera = CameraParams(width=args.width, height=args.height, oversample=args.oversample,
                              hfov_deg=args.fov_deg if args.fov_deg is not None else CameraParams.hfov_deg,
                              projection=args.projection, color=args.encoding != "mono8")
        appearance = (Appearance.none() if args.appearance_seed is None
                      else Appearance.random(args.appearance_seed, len(world.textures), world.bounds_m))
        truth = runtime.latest(keys.SIM_GROUND_TRUTH)
        return SimSource(world, camera, appearance, truth)
    if kind == "device":
        return CaptureSource(int(arg))
    if kind == "video":
        return CaptureSource(arg, loop=args.loop)
    return FolderSource(arg, loop=args.loop)


def main(argv: list[str] | None = None) -> int:
    """Publish frames until SIGINT/SIGTERM."""
    args = build_parser().parse_args(argv)
    if not (args.rate_hz > 0 and args.width > 0 and args.height > 0):
        raise SystemExit("retrace camera: --rate-hz, --width and --height must be positive")
    if not 0.0 <= args.latency_ms <= MAX_LATENCY_MS:
        raise SystemExit(f"retrace camera: --latency-ms must be within 0 … {MAX_LATENCY_MS:.0f}")
    try:
        kind, _ = parse_source(args.source)
        fov = args.fov_deg if args.fov_deg is not None else (CameraParams().hfov_deg if kind == "sim" else 0.0)
        camera_settings = CameraSettings(fov, args.crop_top, args.crop_bottom)
    except (ValueError, ConfigError) as exc:
        raise SystemExit(f"retrace camera: {exc}") from None
    if kind == "sim" and not args.sim_time:
        raise SystemExit("retrace camera: --source sim runs on the simulator's clock: add --sim-time")
    if kind == "sim" and args.rate_hz > 1e9 / GROUND_TRUTH_PERIOD_NS:
        raise SystemExit(f"retrace camera: the simulated camera runs at most at the ground truth's "
                         f"{1e9 / GROUND_TRUTH_PERIOD_NS:.0f} Hz")
    runtime = Node(SPEC, args)
    try:
        source = _make_source(args, runtime)
    except (OSError, WorldError) as exc:
        runtime.log.error("%s", exc)
        runtime.close()
        return 1
    runtime.info.update({"source": args.source, "size": f"{args.width}x{args.height}", "encoding": args.encoding})
    image_pub = runtime.output(keys.CAMERA_IMAGE)
    latency_ns = round(args.latency_ms * 1e6)

    def publish(data: bytes, stamp_ns: int) -> bool:
        try:
            image_pub.put(messages.Image(image_pub.next_seq(), stamp_ns, "camera", args.width, args.height,
                                         args.encoding, data, camera_settings.fov_deg, camera_settings.crop_top,
                                         camera_settings.crop_bottom))
        except messages.MessageError as exc:
            runtime.counters.add("bad_frame")
            runtime.log.warning("frame dropped: %s", exc)
            return False
        runtime.counters.add("frames")
        return True

    def encoded(frame: np.ndarray) -> bytes | None:
        try:
            return encode_frame(to_size(frame, args.width, args.height), args.encoding, args.jpeg_quality)
        except FrameError as exc:
            runtime.counters.add("bad_frame")
            runtime.log.warning("frame dropped: %s", exc)
            return None

    runtime.state = "running"
    try:
        if isinstance(source, SimSource):
            _run_simulated(runtime, source, round(1e9 / args.rate_hz), latency_ns, encoded, publish)
        else:
            for now_ns in runtime.clock.ticks(1.0 / args.rate_hz, runtime.stop_event):
                grabbed = source.grab(now_ns)
                if grabbed is None:
                    runtime.counters.add("no_frame")
                    continue
                data = encoded(grabbed[0])
                if data is not None:
                    publish(data, grabbed[1] - latency_ns)  # read ``latency`` after it was taken
    finally:
        source.close()
        runtime.close()
    return 0


def _run_simulated(runtime: Node, source: SimSource, period_ns: int, latency_ns: int,
                   encoded: Callable[[np.ndarray], bytes | None], publish: Callable[[bytes, int], bool]) -> None:
    """Frames at their sim times from the ground truth of that time, held ``latency_ns`` before
    they go out; a lockstep simulator is told to hold at each frame (and release) time."""
    stop = runtime.stop_event
    # Held at 0 until the clock says where sim time is, so a lockstep simulator cannot pass the
    # first frame's time before the camera knows it
    pace = PaceReporter(runtime, sent_key=keys.CAMERA_IMAGE, hold_ns=0)
    held: FrameDelay[bytes] = FrameDelay(latency_ns)
    if not runtime.clock.wait_until(1, stop):
        return
    index = first_frame_index(runtime.now_ns(), period_ns)
    pace.update(hold_ns=frame_time_ns(index, period_ns))
    while not stop.is_set():
        due_ns = frame_time_ns(index, period_ns)
        release_ns = held.next_due_ns()
        if release_ns is not None and release_ns <= due_ns:  # a held frame goes out first
            if runtime.clock.wait_until(release_ns, stop):
                for data, stamp_ns in held.ready(release_ns):
                    if publish(data, stamp_ns):
                        pace.update(sent_ns=stamp_ns)
                pace.update(hold_ns=min(due_ns, held.next_due_ns() or due_ns))
            continue
        truth = source.wait_truth(due_ns, 0.1)
        if truth is None:
            continue
        if truth.stamp_ns > due_ns + GROUND_TRUTH_PERIOD_NS:  # the simulator ran on without us
            runtime.counters.add("frames_late")
        data = encoded(source.render(truth))
        index = max(index + 1, first_frame_index(truth.stamp_ns + 1, period_ns))
        next_ns = frame_time_ns(index, period_ns)
        if data is not None and latency_ns:
            held.push(data, truth.stamp_ns)  # the pose it shows; out when the latency has passed
        elif data is not None and publish(data, truth.stamp_ns):
            pace.update(sent_ns=truth.stamp_ns)
        pace.update(hold_ns=min(next_ns, held.next_due_ns() or next_ns))
