import json
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from supervisor.wire import json_codec, keys
from supervisor.wire.errors import WireError

NOW = 1_700_000_000_000_000_000


def pose(**over: object) -> bytes:
    body: dict[str, object] = {
        "stamp_ns": NOW,
        "position_m": [1.0, 2.0, 1.5],
        "orientation_wxyz": [1.0, 0.0, 0.0, 0.0],
        "velocity_mps": [0.5, 0.0, 0.0],
    }
    body.update(over)
    return json.dumps(body).encode()


def test_valid_pose_decodes_to_core_value() -> None:
    p = json_codec.decode_pose(pose(), "d1", NOW)
    assert p.drone_id == "d1" and p.stamp_ns == NOW
    assert p.position_m == (1.0, 2.0, 1.5) and p.velocity_mps == (0.5, 0.0, 0.0)


@pytest.mark.parametrize(
    ("payload", "field", "problem"),
    [
        (pose(position_m=[1.0, 2.0]), "position_m", "length 2"),
        (pose(velocity_mps=[1.0, "x", 0.0]), "velocity_mps[1]", "expected a number"),
        (pose(velocity_mps=[1.0, True, 0.0]), "velocity_mps[1]", "expected a number"),
        (pose().replace(b"[1.0, 2.0, 1.5]", b"[1e999, 2.0, 1.5]"), "position_m[0]", "non-finite"),
        (pose(position_m=[0.0, 2e4, 0.0]), "position_m[1]", "out of range"),
        (pose(orientation_wxyz=[2.0, 0.0, 0.0, 0.0]), "orientation_wxyz", "norm"),
        (pose(stamp_ns=NOW + 2_000_000_000), "stamp_ns", "future"),
        (pose(stamp_ns=1.5), "stamp_ns", "integer"),
        (pose(stamp_ns=None), "stamp_ns", "missing"),
        (b'{"stamp_ns": 1, "position_m": [NaN, 0, 0]}', "payload", "non-finite"),
        (b"[1, 2]", "payload", "JSON object"),
        (b"\xff\xfe", "payload", "not JSON"),
    ],
)
def test_refusals_name_field_and_problem(payload: bytes, field: str, problem: str) -> None:
    with pytest.raises(WireError) as exc:
        json_codec.decode_pose(payload, "d1", NOW)
    assert exc.value.field == field
    assert problem in exc.value.problem


def test_command_yaw_optional_and_bounded() -> None:
    c = json_codec.decode_command(b'{"stamp_ns": 5, "velocity_mps": [1, 2, 3]}', "d", NOW)
    assert c.velocity_mps == (1.0, 2.0, 3.0) and c.yaw_rate_rps == 0.0
    with pytest.raises(WireError, match="yaw_rate_rps"):
        json_codec.decode_command(
            b'{"stamp_ns": 5, "velocity_mps": [1, 2, 3], "yaw_rate_rps": 1e6}', "d", NOW
        )


def test_detections_heartbeat_and_person_fields() -> None:
    hb = json_codec.decode_detections(b'{"stamp_ns": 7, "persons": []}', "cam", NOW)
    assert hb.persons == () and hb.source_id == "cam"
    frame = json_codec.decode_detections(
        json.dumps(
            {
                "stamp_ns": 7,
                "persons": [
                    {"id": "a", "position_m": [1, 2, 0], "height_m": 1.8, "position_sigma_m": 0.2}
                ],
            }
        ).encode(),
        "cam",
        NOW,
    )
    p = frame.persons[0]
    assert p.height_m == 1.8 and p.position_sigma_m == 0.2 and p.velocity_mps is None
    with pytest.raises(WireError) as exc:
        json_codec.decode_detections(
            b'{"stamp_ns": 7, "persons": [{"id": "a", "position_m": [0, 0, 0]},'
            b' {"id": "b", "position_m": [0, 0, 0], "position_sigma_m": -1}]}',
            "cam",
            NOW,
        )
    assert exc.value.field == "persons[1].position_sigma_m"
    with pytest.raises(WireError, match="persons"):
        json_codec.decode_detections(b'{"stamp_ns": 7}', "cam", NOW)


def test_encoders_round_trip_through_decoders() -> None:
    p = json_codec.decode_pose(pose(), "d1", NOW)
    assert json_codec.decode_pose(json_codec.encode_pose(p), "d1", NOW) == p
    assert json_codec.finite_or_none(math.inf) is None


def test_keys() -> None:
    assert keys.cmd_vel_limited("d7") == "fleetsafe/drone/d7/cmd_vel_limited"
    assert keys.drone_id_of("fleetsafe/drone/d7/pose") == "d7"
    assert keys.drone_id_of("fleetsafe/detections/cam") is None
    assert keys.source_id_of("fleetsafe/detections/cam") == "cam"
    assert not keys.valid_id("a*b") and keys.valid_id("cam-1")


def test_deeply_nested_payload_is_a_wire_error() -> None:
    with pytest.raises(WireError, match="nested too deeply"):
        json_codec.decode_command(b"[" * 100_000 + b"]" * 100_000, "d", NOW)


def _outcome(fn: object, payload: bytes) -> object:
    try:
        return ("ok", fn(payload))  # type: ignore[operator]
    except WireError as e:
        return ("refused", str(e))
    except (ValueError, UnicodeDecodeError, RecursionError) as e:
        return ("error", type(e).__name__, str(e))


@settings(max_examples=400, deadline=None)
@given(
    payload=st.one_of(
        st.binary(max_size=64),
        st.builds(lambda b: b"{" + b, st.binary(max_size=64)),
        st.builds(
            lambda s, enc: s.encode(enc, "surrogatepass"),
            st.text(max_size=32).map(lambda t: '{"a":' + json.dumps(t) + "}"),
            st.sampled_from(["utf-8", "utf-16", "utf-16-le", "utf-32", "utf-8-sig"]),
        ),
        st.sampled_from([b'{"x":NaN}', b'{"x":-Infinity}', b'{"x":1} x', b"{", b'{"a":1}  ']),
    )
)
def test_fast_loads_equals_json_loads(payload: bytes) -> None:
    """The decoder fast path gives what json.loads gives: values, and the same errors."""

    def reference(p: bytes) -> object:
        return json.loads(p, parse_constant=json_codec._reject_constant)

    assert _outcome(json_codec._loads, payload) == _outcome(reference, payload)


# The parse and the vectors' fast paths (json_codec._loads, _vector) are shortcuts around the
# stdlib decoder and the checked path; each must give what the long way gives, error or value.
_json_texts = st.one_of(
    st.recursive(
        st.none() | st.booleans() | st.floats(allow_nan=False) | st.integers() | st.text(),
        lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=4), c, max_size=4),
        max_leaves=8,
    ).map(json.dumps),
    st.text(max_size=40),
)


def _outcome(f: object, *args: object) -> tuple[str, object]:
    try:
        return "ok", f(*args)  # type: ignore[operator]
    except Exception as exc:  # the same error type and message, or the same value
        return type(exc).__name__, str(exc)


@settings(max_examples=300)
@given(
    body=_json_texts,
    prefix=st.sampled_from(["", "{", '{"a":', "   "]),
    suffix=st.sampled_from(["", " ", "\n\t ", " x", "}", "{}", "NaN", "1"]),
)
def test_fast_parse_is_json_loads(body: str, prefix: str, suffix: str) -> None:
    payload = (prefix + body + suffix).encode("utf-8", "surrogatepass")
    refuse = json_codec._reject_constant
    reference = _outcome(lambda p: json.loads(p, parse_constant=refuse), payload)
    assert _outcome(json_codec._loads, payload) == reference


_elements = st.one_of(
    st.floats(), st.integers(-(10**400), 10**400), st.booleans(), st.none(), st.text(max_size=2)
)


@settings(max_examples=500)
@given(
    v=st.one_of(
        st.lists(st.floats() | st.integers(-(10**400), 10**400), min_size=3, max_size=4),
        st.lists(_elements, min_size=2, max_size=5),
        _elements,
    ),
    n=st.sampled_from([3, 4]),
    bound=st.sampled_from([2.0, 100.0, 10_000.0]),
)
def test_vector_fast_path_is_the_checked_path(v: object, n: int, bound: float) -> None:
    fast = _outcome(json_codec._vector, {"v": v}, "v", "v", n, bound)
    checked = _outcome(json_codec._vector_checked, v, "v", n, bound)
    assert fast == checked


def test_an_integer_beyond_float_is_refused_by_name() -> None:
    """An integer too large for a float (JSON allows any length) was an OverflowError that the
    service counted as a codec bug; it is a refusal naming the field."""
    huge = "1" + "0" * 400
    body = pose().replace(b"[0.5, 0.0, 0.0]", f"[0.5, {huge}, 0.0]".encode())
    with pytest.raises(WireError) as e:
        json_codec.decode_pose(body, "d1", NOW)
    assert e.value.field == "velocity_mps[1]" and "out of range" in str(e.value)
    cmd = f'{{"stamp_ns": {NOW}, "velocity_mps": [0, 0, 0], "yaw_rate_rps": {huge}}}'
    with pytest.raises(WireError) as e:
        json_codec.decode_command(cmd.encode(), "d1", NOW)
    assert e.value.field == "yaw_rate_rps" and "out of range" in str(e.value)


def test_a_stamp_of_hundreds_of_digits_is_refused_as_in_the_future_not_an_overflow() -> None:
    """Found by the native path's differential test: the refusal's text computed the seconds
    ahead as a float, and an integer of 300 digits raised OverflowError (an "internal" error
    that left the drone's command unanswered) instead of naming the stamp."""
    body = {"stamp_ns": 10**300, "velocity_mps": [0.0, 0.0, 0.0]}
    with pytest.raises(WireError, match="more than 1e9 s in the future") as err:
        json_codec.decode_command(json.dumps(body).encode(), "d1", NOW)
    assert err.value.field == "stamp_ns"
