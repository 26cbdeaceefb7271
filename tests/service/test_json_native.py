"""The native fast path (msgspec) is an accelerator of json_codec's checked path, never a rule
of its own: whatever it accepts, the checked path accepts with the same values, bit for bit;
whatever it refuses, the checked path decides and names.

Differential: payloads are built as JSON text (so that duplicates, unknown members, NaN and
Infinity tokens, wrong types and lengths, huge integers and odd number spellings occur), and
every outcome of `decode_command`/`decode_pose` (fast path first) is compared with the checked
path alone (`decode_*_checked`)."""

from __future__ import annotations

import json
from dataclasses import astuple
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from supervisor.wire import json_codec, json_native, limits
from supervisor.wire.errors import WireError

NOW = 1_800_000_000_000_000_000
FUTURE = limits.DEFAULT_MAX_FUTURE_NS


def _canon(v: Any) -> Any:
    """Floats by their bits (so -0.0 differs from 0.0), everything else as it is, with types."""
    if isinstance(v, float):
        return ("float", v.hex())
    if isinstance(v, tuple | list):
        return tuple(_canon(x) for x in v)
    return (type(v).__name__, v)


def _outcome(decode: Any, payload: bytes) -> tuple[Any, ...]:
    try:
        value = decode(payload, "d1", NOW, FUTURE)
    except WireError as e:
        return ("refused", e.field, str(e))
    return ("accepted", type(value).__name__, _canon(astuple(value)))


# ---------------------------------------------------------------- JSON text, token by token

_float_text = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(json.dumps),  # NaN, Infinity, -Infinity
    st.floats(-120.0, 120.0).map(repr),
    st.floats(min_value=0.0, max_value=1e-300).map(repr),  # subnormals and tiny numbers
    st.builds(
        lambda sign, digits, exp: f"{sign}{digits[:1]}.{digits[1:] or '0'}e{exp}",
        st.sampled_from(["", "-"]),
        st.text("0123456789", min_size=1, max_size=40),  # more digits than a double holds
        st.integers(-330, 310),
    ),
)
_int_text = st.one_of(
    st.integers(-(10**6), 10**6).map(str),
    st.integers(-(2**70), 2**70).map(str),
    st.integers(10**300, 10**320).map(str),  # beyond a double
)
_number = st.one_of(_float_text, _int_text)
_scalar = st.one_of(_number, st.sampled_from(["true", "false", "null", '"1.0"', '"x"']))


def _array(item: st.SearchStrategy[str], sizes: tuple[int, ...]) -> st.SearchStrategy[str]:
    return st.one_of(
        st.sampled_from(sizes).flatmap(lambda n: st.lists(item, min_size=n, max_size=n)),
        st.lists(item, max_size=6),
    ).map(lambda xs: "[" + ",".join(xs) + "]")


_unknown_value = st.recursive(
    _scalar
    | st.sampled_from(['"\\u00e9"', '"\\ud800"', '"a\\nb"', "[]", "{}"])
    | st.sampled_from(['"\u00e9"', '"\\ud800"']),  # not ASCII; a lone surrogate
    lambda inner: (
        st.lists(inner, max_size=3).map(lambda xs: "[" + ",".join(xs) + "]")
        | st.lists(inner, max_size=3).map(
            lambda xs: "{" + ",".join(f'"k{i}":{x}' for i, x in enumerate(xs)) + "}"
        )
    ),
    max_leaves=6,
)


def _stamp_text() -> st.SearchStrategy[str]:
    valid = st.integers(NOW - 10**9, NOW + FUTURE).map(str)
    return st.one_of(
        valid,
        valid,
        st.integers(NOW - 10**9, NOW + 2 * FUTURE).map(str),
        st.sampled_from([str(NOW + FUTURE), str(NOW + FUTURE + 1), "-1", "0", f"{NOW}.0"]),
        st.sampled_from(["1.8e18", "true", "null", '"1800000000000000000"', str(2**64 * 10)]),
    )


def _vector(n: int, bound: float) -> st.SearchStrategy[str]:
    near = st.floats(-bound * 1.01, bound * 1.01).map(repr)
    edge = st.sampled_from([repr(bound), repr(-bound), repr(bound * (1 + 1e-16)), "-0", "-0.0"])
    inside = st.one_of(st.floats(-bound, bound).map(repr), st.integers(-9, 9).map(str))
    usual = st.lists(inside, min_size=n, max_size=n).map(lambda xs: "[" + ",".join(xs) + "]")
    return st.one_of(usual, usual, _array(st.one_of(near, edge, _scalar), (n,)))


def _quaternion() -> st.SearchStrategy[str]:
    unit = st.tuples(*[st.floats(-1.05, 1.05)] * 4).map(
        lambda q: "[" + ",".join(repr(c) for c in q) + "]"
    )
    return st.one_of(unit, st.just("[1.0,0.0,0.0,0.0]"), st.just("[1,0,0,0]"), _vector(4, 2.0))


def _members(spec: dict[str, st.SearchStrategy[str]]) -> st.SearchStrategy[list[tuple[str, str]]]:
    required = st.fixed_dictionaries(spec).map(lambda d: list(d.items()))
    extra = st.lists(
        st.one_of(
            st.tuples(st.sampled_from(["x", "frame", "stamp\\u005fns"]), _unknown_value),
            st.tuples(st.sampled_from(sorted(spec)), st.one_of(*spec.values())),  # duplicates
        ),
        max_size=3,
    )
    dropped = st.one_of(st.just(set()), st.just(set()), st.sets(st.sampled_from(sorted(spec))))
    return st.tuples(required, extra, dropped, st.randoms()).map(
        lambda t: _shuffled([m for m in t[0] if m[0] not in t[2]] + t[1], t[3])
    )


def _shuffled(members: list[tuple[str, str]], rnd: Any) -> list[tuple[str, str]]:
    rnd.shuffle(members)
    return members


def _payload(spec: dict[str, st.SearchStrategy[str]]) -> st.SearchStrategy[bytes]:
    ws = st.sampled_from(["", " ", "\n", " \t\r\n"])
    tail = st.sampled_from(["", "", "", "", "", "", "x", ",", "}", "\x00"])
    return st.builds(
        lambda members, a, b, t: (
            a + "{" + ",".join(f'"{k}":{v}' for k, v in members) + "}" + b + t
        ).encode(),
        _members(spec),
        ws,
        ws,
        tail,
    )


_COMMAND = _payload(
    {
        "stamp_ns": _stamp_text(),
        "velocity_mps": _vector(3, limits.MAX_SPEED_MPS),
        "yaw_rate_rps": st.one_of(st.just("null"), st.floats(-60, 60).map(repr), _scalar),
    }
)
_POSE = _payload(
    {
        "stamp_ns": _stamp_text(),
        "position_m": _vector(3, limits.MAX_POSITION_M),
        "orientation_wxyz": _quaternion(),
        "velocity_mps": _vector(3, limits.MAX_SPEED_MPS),
    }
)


@settings(max_examples=1500, deadline=None)
@given(_COMMAND)
def test_a_command_decodes_as_the_checked_path_decodes_it(payload: bytes) -> None:
    fast = json_native.command(payload)
    checked = _outcome(json_codec.decode_command_checked, payload)
    if fast is not None:  # what the native path accepts, the checked path accepts, as parsed
        stamp_ns, velocity_mps, yaw = fast
        obj = json.loads(payload)
        assert _canon((stamp_ns, velocity_mps)) == _canon(
            (obj["stamp_ns"], tuple(float(x) for x in obj["velocity_mps"]))
        )
        assert yaw is None or _canon(yaw) == _canon(float(obj["yaw_rate_rps"]))
        if stamp_ns <= NOW + FUTURE:
            assert checked[0] == "accepted"
    assert _outcome(json_codec.decode_command, payload) == checked


@settings(max_examples=1500, deadline=None)
@given(_POSE)
def test_a_pose_decodes_as_the_checked_path_decodes_it(payload: bytes) -> None:
    fast = json_native.pose(payload)
    checked = _outcome(json_codec.decode_pose_checked, payload)
    if fast is not None:
        obj = json.loads(payload)
        names = ("position_m", "orientation_wxyz", "velocity_mps")
        parsed = tuple(tuple(float(x) for x in obj[k]) for k in names)
        assert _canon(fast) == _canon((obj["stamp_ns"], *parsed))
    assert _outcome(json_codec.decode_pose, payload) == checked


def test_the_examples_cover_both_paths_and_both_answers() -> None:
    """The differential tests above are only worth something if their payloads reach every
    branch: accepted natively, refused natively but accepted by the checked path, refused.
    Derandomized, with room: the middle branch is ~1 % of the examples (3 to 16 in 600 over
    five runs), so 600 random ones missed it once in a while."""
    seen: set[tuple[bool, str]] = set()

    @settings(max_examples=1000, deadline=None, database=None, derandomize=True)
    @given(_COMMAND)
    def sample(payload: bytes) -> None:
        native = json_native.command(payload) is not None
        seen.add((native, _outcome(json_codec.decode_command_checked, payload)[0]))

    sample()
    assert {(True, "accepted"), (False, "accepted"), (False, "refused")} <= seen


# ---------------------------------------------------------------- by hand


def _cmd(extra: str = "", velocity: str = "[0.5,-0.25,0.0]", stamp: int = NOW) -> bytes:
    return f'{{"stamp_ns":{stamp},"velocity_mps":{velocity}{extra}}}'.encode()


@pytest.mark.parametrize(
    ("payload", "native"),
    [
        (_cmd(), True),
        (_cmd(',"velocity_mps":[1,2,3]'), True),  # duplicates: the last wins, as json.loads
        (_cmd(',"x":"\\ud800"'), False),  # a lone surrogate: json accepts, msgspec does not
        (_cmd(',"x":"\u00e9"'), False),  # not ASCII: the checked path decodes UTF-8
        (_cmd(',"x":"' + "a" * json_native.FAST_MAX_BYTES + '"'), False),  # too long to take
        (_cmd(',"x":' + "[" * 400 + "]" * 400), True),  # nested within the size taken
        (_cmd(',"yaw_rate_rps":null'), True),
        (_cmd(',"yaw_rate_rps":true'), False),  # refused: a bool is no number
        (_cmd(',"x":NaN'), False),  # refused: not JSON
        (_cmd(velocity="[1e999,0,0]"), False),  # refused: non-finite
        (_cmd(velocity="[100.0,0,0]"), True),  # the bound itself is allowed, as there
        (_cmd(velocity="[100.00000000000001,0,0]"), False),
        (_cmd(stamp=-1), False),
        (b' {"stamp_ns":1,"velocity_mps":[0,0,0]}\r\n', True),
        (b'\xef\xbb\xbf{"stamp_ns":1,"velocity_mps":[0,0,0]}', False),  # a BOM
    ],
)
def test_by_hand_command_cases(payload: bytes, native: bool) -> None:
    assert (json_native.command(payload) is not None) is native
    assert _outcome(json_codec.decode_command, payload) == _outcome(
        json_codec.decode_command_checked, payload
    )


def test_a_stamp_too_far_ahead_is_refused_by_the_checked_path_with_its_reason() -> None:
    payload = _cmd(stamp=NOW + FUTURE + 1)
    assert json_native.command(payload) is not None  # in range for the schema ...
    with pytest.raises(WireError, match="in the future") as err:  # ... refused with the clock
        json_codec.decode_command(payload, "d1", NOW, FUTURE)
    assert err.value.field == "stamp_ns"


def test_a_quaternion_off_unit_norm_is_refused_by_the_checked_path() -> None:
    payload = (
        f'{{"stamp_ns":{NOW},"position_m":[0,0,1],"orientation_wxyz":[1.1,0,0,0],'
        '"velocity_mps":[0,0,0]}'
    ).encode()
    assert json_native.pose(payload) is not None
    with pytest.raises(WireError, match=r"norm 1\.1000") as err:
        json_codec.decode_pose(payload, "d1", NOW, FUTURE)
    assert err.value.field == "orientation_wxyz"
