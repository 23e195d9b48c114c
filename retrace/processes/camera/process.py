"""``retrace camera``: publishes ``camera/image`` at ``--rate-hz`` of the process clock.

Sources: ``sim`` renders the world (``--world``) from the newest ``sim/ground_truth`` as the
Jackal's camera would see it (75° HFOV, 4× supersampled, area-reduced; ``--appearance-seed``
changes lighting, noise and passers-by for a repeat run) and stamps each image with the ground
truth's stamp — run it with ``--sim-time`` so it ticks on the simulator's clock. ``device:N``,
``video:PATH`` and ``folder:PATH`` read real frames through OpenCV, resized by area to the
output size. A frame that cannot be produced or encoded is counted and skipped.
``--latency-ms`` is the camera's capture-to-read delay: real frames are stamped that much before
they are read; simulated ones are held that long before they are published (see ``latency``).
"""

from __future__ import annotations

import argparse

from retrace import messages
from retrace.bus import keys
from retrace.processes.camera.encoding import FrameError, encode_frame, to_size
from retrace.processes.camera.latency import MAX_LATENCY_MS, FrameDelay
from retrace.processes.camera.sources import CaptureSource, FolderSource, FrameSource, SimSource, parse_source
from retrace.runtime.arguments import ArgumentParser, float_in, int_in, positive_float, positive_int
from retrace.runtime.process import ProcessRuntime, add_process_arguments
from retrace.sim.appearance import Appearance
from retrace.sim.renderer import CameraParams
from retrace.sim.world import WorldError, load_world

#: Largest --latency-ms accepted (a camera slower than this is broken, not late).
#: Tick of the simulated camera while it holds frames (the latency's resolution).
RELEASE_PERIOD_S = 0.01


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the camera process."""
    parser = ArgumentParser(prog="retrace camera", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--source", default="sim", help="sim, device:N, folder:PATH or video:PATH (default sim)")
    parser.add_argument("--width", type=positive_int, default=115, help="output width in px (default 115)")
    parser.add_argument("--height", type=positive_int, default=44, help="output height in px (default 44)")
    parser.add_argument("--rate-hz", type=positive_float, default=10.0,
                        help="frames per second of the clock (default 10)")
    parser.add_argument("--encoding", choices=["mono8", "bgr8", "jpeg"], default="mono8")
    parser.add_argument("--jpeg-quality", type=int_in(1, 100), default=90)
    parser.add_argument("--loop", action="store_true", help="folder/video: start again at the end")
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


def _make_source(args: argparse.Namespace, runtime: ProcessRuntime) -> FrameSource:
    kind, arg = parse_source(args.source)
    if kind == "sim":
        world = load_world(args.world)
        camera = CameraParams(width=args.width, height=args.height, oversample=args.oversample,
                              projection=args.projection, color=args.encoding != "mono8")
        appearance = (Appearance.none() if args.appearance_seed is None
                      else Appearance.random(args.appearance_seed, len(world.textures), world.bounds_m))
        truth = runtime.bus.latest(keys.SIM_GROUND_TRUTH, messages.GroundTruth)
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
    except ValueError as exc:
        raise SystemExit(f"retrace camera: {exc}") from None
    runtime = ProcessRuntime("camera", args)
    try:
        source = _make_source(args, runtime)
    except (OSError, WorldError) as exc:
        runtime.log.error("%s", exc)
        runtime.close()
        return 1
    runtime.info.update({"source": args.source, "size": f"{args.width}x{args.height}", "encoding": args.encoding})
    image_pub = runtime.bus.publisher(keys.CAMERA_IMAGE, messages.Image)
    latency_ns = round(args.latency_ms * 1e6)
    simulated = kind == "sim"
    held: FrameDelay[bytes] | None = FrameDelay(latency_ns) if simulated and latency_ns else None
    frame_period_ns = round(1e9 / args.rate_hz)
    # Held frames go out on a finer tick than the frame rate, so the latency is kept to 10 ms.
    tick_s = 1.0 / args.rate_hz if held is None else min(1.0 / args.rate_hz, RELEASE_PERIOD_S)
    next_grab_ns: int | None = None

    def publish(data: bytes, stamp_ns: int) -> None:
        try:
            image_pub.put(messages.Image(image_pub.next_seq(), stamp_ns, "camera", args.width, args.height,
                                         args.encoding, data))
        except messages.MessageError as exc:
            runtime.counters.add("bad_frame")
            runtime.log.warning("frame dropped: %s", exc)
            return
        runtime.counters.add("frames")

    runtime.state = "running"
    try:
        for now_ns in runtime.clock.ticks(tick_s, runtime.stop_event):
            if held is not None:
                for data, stamp_ns in held.ready(now_ns):
                    publish(data, stamp_ns)
                if next_grab_ns is not None and now_ns < next_grab_ns:
                    continue
                if next_grab_ns is None or now_ns - next_grab_ns > frame_period_ns:  # first, or far behind
                    next_grab_ns = now_ns
                next_grab_ns += frame_period_ns
            grabbed = source.grab(now_ns)
            if grabbed is None:
                runtime.counters.add("no_frame")
                continue
            frame, stamp_ns = grabbed
            try:
                data = encode_frame(to_size(frame, args.width, args.height), args.encoding, args.jpeg_quality)
            except FrameError as exc:
                runtime.counters.add("bad_frame")
                runtime.log.warning("frame dropped: %s", exc)
                continue
            if held is not None:
                held.push(data, stamp_ns)  # the pose it shows; out when the latency has passed
            else:
                publish(data, stamp_ns if simulated else stamp_ns - latency_ns)
    finally:
        source.close()
        runtime.close()
    return 0
