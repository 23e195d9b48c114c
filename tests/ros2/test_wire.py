"""The wire formats of retrace.ros2 against the design document's examples, the hashes ROS 2 ships
and an independent construction of each (tests/ros2/peer.py, zenoh-ext's own serializer)."""

from __future__ import annotations

import pytest
import zenoh.ext

from retrace.ros2 import attachment, liveliness, names, types
from tests.ros2 import peer

# The examples of rmw_zenoh's design document (jazzy branch), character for character.
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
DOC_CHATTER_KEY = "0/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
DOC_ROBOT1_KEY = "0/robot1/chatter/std_msgs::msg::dds_::String_/" + STRING_HASH
DOC_LISTENER_NODE = "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
DOC_LISTENER_SUB = ("@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::"
                    "String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,")
DOC_TALKER_PUB = ("@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::"
                  "String_/RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,7:,:,:,,")


@pytest.mark.parametrize("msgtype", sorted(peer.PUBLISHED_HASHES))
def test_type_hashes_equal_the_published_ones(msgtype: str) -> None:
    assert types.type_hash(msgtype) == peer.PUBLISHED_HASHES[msgtype]


def test_keys_of_the_design_document_and_of_a_jackal() -> None:
    assert names.rmw_zenoh_key(0, "/chatter", "std_msgs/msg/String") == DOC_CHATTER_KEY
    assert names.rmw_zenoh_key(0, names.qualified_name("/robot1", "chatter"), "std_msgs/msg/String") == DOC_ROBOT1_KEY
    name = names.qualified_name("j100_0001", "cmd_vel")
    assert name == "/j100_0001/cmd_vel"
    assert names.rmw_zenoh_key(0, name, types.TWIST_STAMPED) == peer.data_key(0, name, types.TWIST_STAMPED)
    assert names.topic_key(names.RMW_ZENOH, name, types.TWIST_STAMPED, domain_id=7).startswith(
        "7/j100_0001/cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/RIHS01_5f0fcd4f")
    # zenoh-bridge-ros2dds: the name without its leading slash, under the bridge's namespace
    assert names.topic_key(names.ROS2DDS, name, types.TWIST) == "j100_0001/cmd_vel"
    assert names.ros2dds_key(name, "/fleet") == "fleet/j100_0001/cmd_vel"
    # absolute topics ignore the namespace; bad names are refused
    assert names.qualified_name("j100_0001", "/diagnostics") == "/diagnostics"
    for bad in ("cmd vel", "a//b", "9lives", ""):
        with pytest.raises(ValueError):
            names.qualified_name("/", bad)
    with pytest.raises(ValueError):
        names.rmw_zenoh_key(233, name, types.TWIST)


def test_attachment_is_the_documents_33_bytes_and_zenoh_ext_serialization() -> None:
    gid = bytes(range(16))
    att = attachment.Attachment(5, 1_700_000_000_123_456_789, gid)
    wire = att.encode()
    assert wire == peer.pack_attachment(5, 1_700_000_000_123_456_789, gid)
    # rmw_zenoh writes it with zenoh-ext's serializer: zenoh-python's gives the same bytes
    assert wire == zenoh.ext.z_serialize((zenoh.ext.Int64(5), zenoh.ext.Int64(1_700_000_000_123_456_789),
                                          gid)).to_bytes()
    assert attachment.decode_attachment(wire) == att
    assert attachment.decode_attachment(wire + b"more") == att  # trailing bytes ignored, as rmw_zenoh does
    with pytest.raises(attachment.AttachmentError, match="32 B"):
        attachment.decode_attachment(wire[:32])
    with pytest.raises(attachment.AttachmentError, match="length byte"):
        attachment.decode_attachment(wire[:16] + b"\x08" + wire[17:])
    with pytest.raises(attachment.AttachmentError):
        attachment.Attachment(1, 1, b"short").encode()


def test_sequence_tracker_counts_losses_per_publisher() -> None:
    tracker = attachment.SequenceTracker()
    a, b = bytes(16), bytes([1]) * 16
    seen = [tracker.see(attachment.Attachment(s, 0, g)) for s, g in ((1, a), (2, a), (1, b), (5, a), (5, a), (2, b))]
    assert seen == [0, 0, 0, 2, 0, 0]
    assert (tracker.lost, tracker.repeated) == (2, 1)


def test_liveliness_tokens_of_the_design_document() -> None:
    listener = liveliness.node(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "/", "listener")
    assert listener.token() == DOC_LISTENER_NODE
    sub = liveliness.endpoint(listener, 10, liveliness.SUBSCRIPTION, "/chatter", "std_msgs/msg/String")
    assert sub.token() == DOC_LISTENER_SUB
    talker = liveliness.node(2, "8b20917502ee955ac4476e0266340d5c", 0, "/", "talker")
    pub = liveliness.endpoint(talker, 10, liveliness.PUBLISHER, "/chatter", "std_msgs/msg/String",
                              liveliness.Qos(depth=7))
    assert pub.token() == DOC_TALKER_PUB
    for token in (DOC_LISTENER_NODE, DOC_LISTENER_SUB, DOC_TALKER_PUB):
        assert liveliness.parse_token(token).token() == token
    parsed = liveliness.parse_token(DOC_TALKER_PUB)
    assert (parsed.kind, parsed.topic, parsed.msgtype, parsed.qos.depth) == ("MP", "/chatter", "std_msgs/msg/String", 7)
    # the GID is XXH3-128 of the token, as the peer computes it
    assert pub.gid() == peer.token_gid(DOC_TALKER_PUB) and len(pub.gid()) == 16


def test_namespaced_endpoint_token_splits_as_the_document_says() -> None:
    owner = liveliness.node(0, "15dab9ca29547d19609f2a700410f2c1", 0, "/j100_0001", "retrace_bridge")
    token = liveliness.endpoint(owner, 1, liveliness.PUBLISHER, "/j100_0001/cmd_vel", types.TWIST_STAMPED).token()
    fields = peer.split_token(token)
    assert fields["mangled_namespace"] == "%j100_0001" and fields["node_name"] == "retrace_bridge"
    assert fields["mangled_qualified_name"] == "%j100_0001%cmd_vel"
    assert fields["type_name"] == peer.dds_type(types.TWIST_STAMPED)
    assert fields["type_hash"] == peer.PUBLISHED_HASHES[types.TWIST_STAMPED]
    assert fields["qos"] == peer.QOS_KEEP_LAST_10 and fields["entity_kind"] == "MP"


def test_qos_chunk_round_trips_and_refuses_junk() -> None:
    odd = liveliness.Qos(liveliness.BEST_EFFORT, liveliness.TRANSIENT_LOCAL, liveliness.KEEP_ALL, 42, (1, 500),
                         (None, None), 3, (2, None))
    assert odd.keyexpr() == "2:1:2,:1,500:,:3,2,"
    assert liveliness.Qos.parse(odd.keyexpr()) == odd
    assert liveliness.Qos.parse("::,:,:,:,,") == liveliness.Qos(depth=42)
    for junk in ("::,10", "::,x:,:,:,,", "::,10:,:,:,", "a::,10:,:,:,,"):
        with pytest.raises(liveliness.LivelinessError):
            liveliness.Qos.parse(junk)


@pytest.mark.parametrize("junk", [
    "retrace/jackal/@live/x/y/z", "@ros2_lv/0/zid/0/0/NN/%/%", "@ros2_lv/0/zid/0/0/XX/%/%/n",
    "@ros2_lv/a/zid/0/0/NN/%/%/n", DOC_TALKER_PUB.rsplit("/", 1)[0], "@ros2_lv/0/zid/0/0/NN/%//n",
])
def test_parse_token_refuses_what_is_not_a_token(junk: str) -> None:
    with pytest.raises(liveliness.LivelinessError):
        liveliness.parse_token(junk)
