"""rmw_zenoh's wire formats against the reference note's vectors (rmw_zenoh_px4.md §1, §4).

Every expected value below is copied from the note, not computed with the code under test.
"""

from __future__ import annotations

import pytest

from supervisor.wire import cdr, keys, rmw_zenoh
from supervisor.wire.errors import WireError
from supervisor.wire.rmw_zenoh import BEST_EFFORT, TRANSIENT_LOCAL, Node, Qos

TWIST_HASH = "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
ZID = "1d8a3f0c2b4e5f60718293a4b5c6d7e8"  # the note's made-up zid
TV1 = "0/drone1/cmd_vel/geometry_msgs::msg::dds_::Twist_/" + TWIST_HASH
TV4 = "@ros2_lv/0/1d8a3f0c2b4e5f60718293a4b5c6d7e8/0/0/NN/%/%/fleetsafe"
TV6 = (
    "@ros2_lv/0/1d8a3f0c2b4e5f60718293a4b5c6d7e8/0/1/MP/%/%/fleetsafe/%drone1%cmd_vel/"
    f"geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}/::,10:,:,:,,"
)
TV7 = (
    "@ros2_lv/0/1d8a3f0c2b4e5f60718293a4b5c6d7e8/0/2/MS/%/%/fleetsafe/%drone1%cmd_vel_raw/"
    f"geometry_msgs::msg::dds_::Twist_/{TWIST_HASH}/::,10:,:,:,,"
)
TV8 = bytes.fromhex("44001bcb8e68c38690e105e8d4014368")
TV9 = bytes.fromhex(
    "0100000000000000" "15cd853dfe9c9717" "10" "44001bcb8e68c38690e105e8d4014368"
)  # fmt: skip
TV10 = bytes.fromhex(
    "00010000" "000000000000f03f" "0000000000000000" "0000000000000000"
    "0000000000000000" "0000000000000000" "000000000000e03f"
)  # fmt: skip


def test_data_key_tv1_and_design_doc_examples() -> None:
    assert rmw_zenoh.topic_key(0, "/drone1/cmd_vel", rmw_zenoh.TWIST, TWIST_HASH) == TV1
    assert keys.rmw_cmd_vel(0, "drone1", "jazzy") == TV1
    # design.md: a namespaced topic keeps its inner '/'; one leading and trailing '/' go
    string_hash = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    got = rmw_zenoh.topic_key(0, "/robot1/chatter/", "std_msgs::msg::dds_::String_", string_hash)
    assert got == f"0/robot1/chatter/std_msgs::msg::dds_::String_/{string_hash}"


def test_keys_per_domain_and_distro() -> None:
    assert keys.rmw_odom(7, "a/b", "rolling") == (
        "7/a/b/odom/nav_msgs::msg::dds_::Odometry_/"
        "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
    )
    assert keys.rmw_cmd_vel_limited(0, "drone1", "humble") == (
        "0/drone1/cmd_vel_limited/geometry_msgs::msg::dds_::Twist_/TypeHashNotSupported"
    )


def test_tokens_tv4_tv6_tv7() -> None:
    node = Node(0, ZID, 0, "fleetsafe")
    assert node.token() == TV4
    q10 = Qos(depth=10)
    assert node.endpoint_token(1, "MP", "/drone1/cmd_vel", rmw_zenoh.TWIST, TWIST_HASH, q10) == TV6
    got = node.endpoint_token(2, "MS", "/drone1/cmd_vel_raw", rmw_zenoh.TWIST, TWIST_HASH, q10)
    assert got == TV7


def test_qos_chunks_tv5() -> None:
    assert rmw_zenoh.qos_chunk(Qos(depth=10)) == "::,10:,:,:,,"
    assert rmw_zenoh.qos_chunk(Qos(reliability=BEST_EFFORT, depth=5)) == "2::,5:,:,:,,"
    assert rmw_zenoh.qos_chunk(Qos(durability=TRANSIENT_LOCAL, depth=1)) == ":1:,1:,:,:,,"
    # design.md's talker: RELIABLE / VOLATILE / KEEP_LAST 7
    assert rmw_zenoh.qos_chunk(Qos(depth=7)) == "::,7:,:,:,,"


def test_gid_tv8() -> None:
    assert rmw_zenoh.gid_of(TV6) == TV8


def test_attachment_tv9_round_trip() -> None:
    assert rmw_zenoh.encode_attachment(1, 1_700_000_000_123_456_789, TV8) == TV9
    a = rmw_zenoh.decode_attachment(TV9)
    assert (a.sequence, a.source_time, a.gid) == (1, 1_700_000_000_123_456_789, TV8)


def test_attachment_source_counts_from_one_with_a_stable_gid() -> None:
    src = rmw_zenoh.AttachmentSource(TV8)
    got = [rmw_zenoh.decode_attachment(src.next(1_700_000_000_123_456_789 + k)) for k in range(5)]
    assert [a.sequence for a in got] == [1, 2, 3, 4, 5]
    assert {a.gid for a in got} == {TV8}
    sixth = rmw_zenoh.decode_attachment(src.next(1_700_000_000_123_456_789))
    assert sixth.sequence == 6 and src.sequence == 6


def test_px4_attachment_is_accepted_whatever_its_time() -> None:
    # PX4 writes µs since boot as the time and its board GUID as the GID (note §2.5)
    px4 = bytes.fromhex("070000000000000040420f000000000010") + bytes(range(16))
    a = rmw_zenoh.decode_attachment(px4)
    assert (a.sequence, a.source_time) == (7, 1_000_000)


@pytest.mark.parametrize(
    ("raw", "field", "words"),
    [
        (b"", "attachment", "0 bytes"),
        (TV9[:32], "attachment", "32 bytes"),
        (TV9 + b"\x00", "attachment", "34 bytes"),
        (TV9[:16] + b"\x0f" + TV9[17:], "attachment.gid", "length byte 15"),
        (b"\x00" * 8 + TV9[8:], "attachment.sequence_number", "start at 1"),
        (b"\x0fsequence_number" + b"\x00" * 40, "attachment", "labelled"),
    ],
)
def test_malformed_attachments_are_refused_by_name(raw: bytes, field: str, words: str) -> None:
    with pytest.raises(WireError) as err:
        rmw_zenoh.decode_attachment(raw)
    assert err.value.field == field and words in str(err.value)


def test_twist_cdr_tv10() -> None:
    assert cdr.encode_twist(cdr.Twist((1.0, 0.0, 0.0), (0.0, 0.0, 0.5))) == TV10
    assert cdr.decode_twist(TV10) == cdr.Twist((1.0, 0.0, 0.0), (0.0, 0.0, 0.5))
