"""`retrace view` against an independent Foxglove WebSocket client (the ``websockets`` package,
speaking the Foxglove WebSocket protocol as the foxglove/ws-protocol repository specifies it, with
the subprotocol foxglove-sdk 0.30
accepts): the channel advertisements, the server's time, and messages that decode."""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import threading
import time
from collections.abc import Callable

import pytest
import websockets

from retrace.bus import Bus
from tests.conftest import free_port, wait_for
from tests.viewing.decoding import Decoder
from tests.viewing.runs import make_route, robot
from tests.viewing.test_export import EXPECTED

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA, TIME = 0x01, 0x02


def publish_run(bus: Bus, stop: threading.Event) -> None:
    """The test run's messages on the bus, again and again (stamps moved on each round), ~10× real time."""
    publishers = {}
    offset = 0
    while not stop.is_set():
        items = robot("")
        for key, message in items:
            stream = key.lstrip("/")
            if stream not in publishers:
                publishers[stream] = bus.publisher(stream, type(message))
            fields = {**message.to_dict(), "stamp_ns": message.stamp_ns + offset}
            publishers[stream].put(type(message)(**fields))
            if stream == "odom":
                time.sleep(0.002)
            if stop.is_set():
                return
        offset += items[-1][1].stamp_ns


async def watch(port: int, complete: Callable[[dict[str, list]], bool],
                seconds: float) -> tuple[dict, dict[int, dict], dict[str, list], list[int]]:
    """Connect, subscribe to every channel as it is advertised, collect decoded messages and times
    until ``complete(received)`` or ``seconds`` have passed."""
    decoder = Decoder()
    channels: dict[int, dict] = {}
    received: dict[str, list] = {}
    times: list[int] = []
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], max_size=2**26,
                                  close_timeout=1) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info = json.loads(await asyncio.wait_for(ws.recv(), 10))
        assert info["op"] == "serverInfo"
        end = time.monotonic() + seconds
        while time.monotonic() < end and not complete(received):
            try:
                frame = await asyncio.wait_for(ws.recv(), max(0.05, end - time.monotonic()))
            except TimeoutError:
                break
            if isinstance(frame, str):
                message = json.loads(frame)
                if message["op"] == "advertise":
                    subscriptions = []
                    for channel in message["channels"]:
                        channels[channel["id"]] = channel
                        schema = channel["schema"].encode()
                        if channel["encoding"] == "protobuf":  # binary schemas travel base64-encoded
                            schema = base64.b64decode(channel["schema"])
                        decoder.add(channel["topic"], channel["encoding"], channel["schemaName"],
                                    channel.get("schemaEncoding", ""), schema)
                        subscriptions.append({"id": channel["id"], "channelId": channel["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
                continue
            opcode = frame[0]
            if opcode == TIME:
                times.append(struct.unpack_from("<Q", frame, 1)[0])
            elif opcode == MESSAGE_DATA:
                subscription, receive_ns = struct.unpack_from("<IQ", frame, 1)
                topic = channels[subscription]["topic"]
                received.setdefault(topic, []).append((receive_ns, decoder.decode(topic, frame[13:])))
    return info, channels, received, times


TF_FRAMES = {("world", "odom"), ("odom", "base_link"), ("odom", "route")}


def tf_frames(received: dict[str, list]) -> set[tuple[str, str]]:
    return {(tf["parent_frame_id"], tf["child_frame_id"]) for _, v in received.get("/tf", []) for tf in v["transforms"]}


def repeating_logged(received: dict[str, list]) -> bool:
    return any(log["name"] == "planner/repeat" and log["message"] == "repeating route"
               for _, log in received.get("/log", []))


def everything_seen(received: dict[str, list]) -> bool:
    """Every expected channel, every transform and the planner's log line. The run repeats, and
    the client subscribes somewhere in a round, so the first /log or /tf it gets may be another
    one: stopping at the first message of each channel would race the publisher."""
    return set(EXPECTED) <= set(received) and tf_frames(received) >= TF_FRAMES and repeating_logged(received)


@pytest.mark.slow
def test_view_serves_the_namespace_to_a_foxglove_client(processes, bus, tmp_path):
    route = make_route(tmp_path / "route")
    port = free_port()
    viewer = processes.start("view", "--port", str(port), "--route", str(route), "--sim-time")
    assert wait_for(lambda: "Foxglove: open" in processes.log_of(viewer), 30), processes.log_of(viewer)
    stop = threading.Event()
    publisher = threading.Thread(target=publish_run, args=(bus, stop), daemon=True)
    publisher.start()
    try:
        info, channels, received, times = asyncio.run(watch(port, everything_seen, 40))
    finally:
        stop.set()
        publisher.join(10)
    advertised = {c["topic"]: (c["encoding"], c["schemaName"]) for c in channels.values()}
    print("\nchannels advertised by retrace view:")
    for topic in sorted(advertised):
        encoding, schema = advertised[topic]
        print(f"  {topic:<26} {encoding:<9} {schema}")
    assert "time" in info["capabilities"]
    assert {t: advertised.get(t) for t in EXPECTED} == EXPECTED
    assert set(EXPECTED) <= set(received), sorted(set(EXPECTED) - set(received))
    # Sim time throughout: the server's clock and the messages' receive times are stamps (seconds, not epoch).
    assert times and max(times) < 10**12
    odom_times = [t for t, _ in received["/odom"]]
    assert odom_times == sorted(odom_times) and odom_times[-1] < 10**12
    receive_ns, odom = received["/odom"][-1]
    assert odom["stamp_ns"] == receive_ns and odom["type"] == "retrace.WheelOdometry"
    (_, keyframes), *_ = received["/route/keyframes"]  # sent on subscription, though logged before it
    assert len(keyframes["poses"]) == 30
    assert tf_frames(received) >= TF_FRAMES
    assert repeating_logged(received)
