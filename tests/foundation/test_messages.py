"""The schema module: every message round-trips, and decode refuses bad payloads with a reason."""

from __future__ import annotations

import math

import msgpack
import pytest

from retrace import messages as m


def examples() -> list[m.Message]:
    """One valid instance of every registered message type."""
    return [
        m.Image(1, 10, "camera", 4, 2, "mono8", bytes(8)),
        m.Image(2, 11, "camera", 2, 2, "bgr8", bytes(12)),
        m.Image(3, 12, "camera", 640, 480, "jpeg", b"\xff\xd8jpeg"),
        m.WheelOdometry(1, 5, "odom", 1.0, -2.0, 0.5, 0.3, 0.1, 10.0, 10.5, 0.29, 0.31),
        m.GroundTruth(1, 5, "world", 1.0, 2.0, 3.0, 0.1, 0.0, 0.2, "indoor"),
        m.Clock(1, 1_000_000_000, "", 4.0),
        m.Pace(1, 1_000_000_000, "", "camera", 1_100_000_000, "camera/image", 1_000_000_000),
        m.Pace(2, 1_000_000_000, "", "planner", upstream="camera/image", handled_ns=900_000_000,
               window_ns=100_000_000, leaving=True),
        m.VelocityCommand(7, 99, "base_link", 0.35, -0.2, "smc"),
        m.ActiveController(1, 2, "", "smc", "request"),
        m.RobotStatus(1, 2, "", False, "velocity", 26.1, ("left_driver_fault",), True, False),
        m.Reference(1, 2, "odom", 1.0, 2.0, 0.1, 0.35, 0.0, 0.0, 0.0, 12, 0.4, False),
        m.Correction(1, 2, "", 0.01, -0.02, 5, (4, 5, 6), (-3, 0, 2), (0.2, 0.5, 0.3), 0.004),
        m.Correction(1, 2, "", 0.01, -0.02, 5, (4, 5, 6), (-3, 0, 2), (0.2, 0.5, 0.3), 0.004, belief_lambda=5.2,
                     route_x_m=1.0, route_y_m=-2.0, route_yaw_rad=0.5),
        m.Correction(1, 3, "", 0.0, 0.0, -1, (), (), (), 0.0, "skipped: 16 newer frames waited", 2_900_000),
        m.PlannerState(1, 2, "", "repeating", "lab", "", 5, 100),
        m.PlannerSetup(1, 2, "", "/routes/lab", "ab" * 32, "[planner]\nspeed_mps = 0.35\n"),
        m.Ping(1, 2, "", b"xx"),
        m.Pong(1, 2, "", 1, 2),
        m.ProcessStatus(0, 1, "", "planner", "planner", "abcd1234", 42, "host", 0, "running",
                        {"received": 3}, {"route": "lab"}),
        m.ServiceReply(0, 1, "", True, "ok", {"active": "smc"}),
        m.LogRecord(3, 4, "", "WARNING", "retrace.bus", "planner/repeat", "rejected a message"),
    ]


def test_every_type_is_exercised() -> None:
    assert {type(e) for e in examples()} == set(m.MESSAGE_TYPES.values())


@pytest.mark.parametrize("message", examples(), ids=lambda e: type(e).__name__)
def test_round_trip(message: m.Message) -> None:
    payload = m.encode(message)
    assert m.decode(type(message), payload) == message
    assert m.decode_any(payload) == message
    assert m.peek_type(payload) == message.SCHEMA


def test_a_correction_recorded_before_the_sideways_field_still_reads() -> None:
    body = _body(m.Correction(1, 2, "", 0.01, -0.02, 5, (4, 5, 6), (-3, 0, 2), (0.2, 0.5, 0.3), 0.004))
    del body["lateral_correction_m"]
    assert m.decode(m.Correction, msgpack.packb(body)).lateral_correction_m == 0.0


def _body(message: m.Message) -> dict:
    return msgpack.unpackb(m.encode(message))


def _odom() -> m.WheelOdometry:
    return m.WheelOdometry(1, 5, "odom", 1.0, -2.0, 0.5, 0.3, 0.1, 10.0, 10.5, 0.29, 0.31)


@pytest.mark.parametrize(
    ("mutate", "reason"),
    [
        (lambda b: b.pop("x_m"), "missing field 'x_m'"),
        (lambda b: b.update(x_m="1.0"), "expected a number"),
        (lambda b: b.update(x_m=float("nan")), "not finite"),
        (lambda b: b.update(vx_mps=float("inf")), "not finite"),
        (lambda b: b.update(seq=1.5), "expected an integer"),
        (lambda b: b.update(seq=True), "expected an integer"),
        (lambda b: b.update(v=2), "schema version 2"),
        (lambda b: b.update(type="retrace.Image"), "expected a retrace.WheelOdometry"),
        (lambda b: b.pop("type"), "got type None"),
    ],
)
def test_decode_rejects_with_reason(mutate, reason: str) -> None:
    body = _body(_odom())
    mutate(body)
    with pytest.raises(m.MessageError, match=reason):
        m.decode(m.WheelOdometry, msgpack.packb(body))


def test_not_msgpack_and_not_a_map() -> None:
    with pytest.raises(m.MessageError, match="not msgpack"):
        m.decode(m.WheelOdometry, b"\xc1\xc1\xc1")
    with pytest.raises(m.MessageError, match="expected a map"):
        m.decode(m.WheelOdometry, msgpack.packb([1, 2, 3]))


def test_oversized_payload_refused_before_parsing() -> None:
    with pytest.raises(m.MessageError, match="exceeds"):
        m.decode(m.VelocityCommand, bytes(m.SMALL_PAYLOAD_BYTES + 1))
    with pytest.raises(m.MessageError, match="exceeds"):
        m.encode(m.Ping(1, 1, "", bytes(m.SMALL_PAYLOAD_BYTES)))


def test_encode_refuses_nan() -> None:
    with pytest.raises(m.MessageError, match="not finite"):
        m.encode(m.VelocityCommand(1, 1, "", math.nan, 0.0, "smc"))


def test_cross_field_checks() -> None:
    with pytest.raises(m.MessageError, match="needs 12 B"):
        m.encode(m.Image(1, 1, "", 2, 2, "bgr8", bytes(11)))
    with pytest.raises(m.MessageError, match="encoding"):
        m.encode(m.Image(1, 1, "", 2, 2, "rgba", bytes(16)))
    with pytest.raises(m.MessageError, match="differ in length"):
        m.encode(m.Correction(1, 2, "", 0.0, 0.0, 1, (1, 2), (0,), (0.1, 0.2)))
    with pytest.raises(m.MessageError, match="absurd"):
        m.encode(m.VelocityCommand(1, 1, "", 50.0, 0.0, "smc"))
    with pytest.raises(m.MessageError, match="planner state"):
        m.encode(m.PlannerState(1, 1, "", "dancing"))


def test_unknown_fields_are_ignored_missing_defaults_filled() -> None:
    body = _body(m.RobotStatus(1, 2, "", False, "velocity", 26.0))
    body["future_field"] = 3
    del body["faults"]
    decoded = m.decode(m.RobotStatus, msgpack.packb(body))
    assert decoded.faults == ()


def test_decode_any_unknown_type() -> None:
    with pytest.raises(m.MessageError, match="unknown message type"):
        m.decode_any(msgpack.packb({"type": "foreign.Thing", "v": 1}))
