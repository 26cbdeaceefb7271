"""`Ingest.process` writes an iteration's valid commands to the state once its inputs are all
decoded (`Ingest._apply_commands`): the state must end exactly as applying every input in turn
leaves it, whichever way the held commands are written (one by one or as rows)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from supervisor.core.clock import ManualClock
from supervisor.core.inputs import VelocityCommand
from supervisor.core.state import ROW_ARRAYS, FleetState
from supervisor.service import ingest as ingest_module
from supervisor.service.config import parse_config
from supervisor.service.supervisor import Supervisor
from supervisor.service.transport import InMemoryTransport
from supervisor.wire import keys

T0 = 1_800_000_000_000_000_000
DRONES = ("d0", "d1", "d2")
CONFIG = parse_config(
    {"supervisor_id": "s", "drones": [{"id": d} for d in DRONES], "sources": []}, "<test>"
)


def _supervisor() -> Supervisor:
    return Supervisor(CONFIG, InMemoryTransport(), ManualClock(T0))


def _payload(kind: str, ok: bool, stamp_ns: int, x: float) -> bytes:
    if not ok:  # refused, each in its own way
        return b'{"stamp_ns": 1, "velocity_mps": [1.0, 2.0]}' if x > 0 else b"not json"
    if kind == "cmd_vel":
        return json.dumps({"stamp_ns": stamp_ns, "velocity_mps": [x, -x, 0.1]}).encode()
    return json.dumps({
        "stamp_ns": stamp_ns, "position_m": [x, 1.0, 1.5], "orientation_wxyz": [1, 0, 0, 0],
        "velocity_mps": [0.0, 0.0, 0.0],
    }).encode()  # fmt: skip


_items = st.lists(
    st.tuples(
        st.sampled_from(DRONES),
        st.sampled_from(["cmd_vel", "pose"]),
        st.booleans(),
        st.integers(T0 - 10**9, T0 + 10**8),  # stamps before and after their arrival
        st.floats(-2.0, 2.0),
        st.integers(0, 10**6),  # arrival offset
    ),
    max_size=24,
)


def _state(fleet: FleetState) -> tuple[object, ...]:
    return (*(getattr(fleet, name).tolist() for name in ROW_ARRAYS), list(fleet.invalid_reason))


@settings(max_examples=300, deadline=None)
@given(script=_items, rows_min=st.sampled_from([1, 2, 16]))
def test_an_iterations_commands_leave_the_state_as_each_in_turn_does(
    script: list[tuple[str, str, bool, int, float, int]], rows_min: int
) -> None:
    """Mixed valid and refused poses and commands, several per drone in one call (the inbox
    keeps one per key; a caller of `process` may pass more): one call against one call per
    input, with the rows write forced (`rows_min` 1 and 2) or the default threshold."""
    items = [
        (kind, keys.cmd_vel(d) if kind == "cmd_vel" else keys.pose(d),
         _payload(kind, ok, stamp, x), T0 + dt, None)
        for d, kind, ok, stamp, x, dt in script
    ]  # fmt: skip
    one_by_one, at_once = _supervisor(), _supervisor()
    served_each = [one_by_one.ingest.process([item]) for item in items]
    with pytest.MonkeyPatch.context() as m:
        m.setattr(ingest_module, "APPLY_ROWS_MIN", rows_min)
        served = at_once.ingest.process(items)
    assert _state(at_once.fleet) == _state(one_by_one.fleet)
    assert served == list(dict.fromkeys(i for s in served_each for i in s))
    assert at_once.ingest.accepted == one_by_one.ingest.accepted


def test_the_rows_write_refuses_a_drone_twice() -> None:
    fleet = FleetState(list(DRONES), (0, 0, 0))
    with pytest.raises(ValueError, match="appears twice"):
        fleet.apply_command_rows([1, 1], [(0.0, 0.0, 0.0)] * 2, [0.0, 0.0], [T0, T0])


def test_the_rows_write_is_apply_command_for_each() -> None:
    rows_fleet, each_fleet = (
        FleetState(list(DRONES), (0, 0, 0)),
        FleetState(list(DRONES), (0, 0, 0)),
    )
    each_fleet.reject_command("d2", "bad")
    rows_fleet.reject_command("d2", "bad")
    cmds = [VelocityCommand("d2", T0 + 5, (0.5, -0.25, 1.0), 0.3),
            VelocityCommand("d0", T0 - 5, (1e-300, 0.0, -0.0), -0.1)]  # fmt: skip
    for c in cmds:
        each_fleet.apply_command(c, T0)
    rows_fleet.apply_command_rows(
        [2, 0], [c.velocity_mps for c in cmds], [c.yaw_rate_rps for c in cmds],
        [min(c.stamp_ns, T0) for c in cmds],
    )  # fmt: skip
    assert _state(rows_fleet) == _state(each_fleet)
    assert np.array_equal(rows_fleet.cmd_stamp_ns[[2, 0]], [T0, T0 - 5])


def test_a_command_the_arrays_refuse_costs_only_itself() -> None:
    """A decoded value the state's arrays cannot take (a codec bug) fails the rows write; the
    held commands are then written one by one and only the bad one is lost, as an internal
    error, as when commands were written as they were decoded."""
    config = parse_config(
        {"supervisor_id": "s", "drones": [{"id": f"d{i}"} for i in range(20)], "sources": []},
        "<test>",
    )
    sup = Supervisor(config, InMemoryTransport(), ManualClock(T0))
    real = ingest_module.json_codec.decode_command

    def decode(payload: bytes, drone_id: str, *args: int) -> VelocityCommand:
        cmd = real(payload, drone_id, *args)
        if drone_id != "d7":
            return cmd
        return VelocityCommand(drone_id, cmd.stamp_ns, (1.0, 2.0), 0.0)  # type: ignore[arg-type]

    items = [("cmd_vel", keys.cmd_vel(f"d{i}"), _payload("cmd_vel", True, T0, 0.5), T0, None)
             for i in range(20)]  # fmt: skip
    with pytest.MonkeyPatch.context() as m:
        m.setattr(ingest_module.json_codec, "decode_command", decode)
        sup.ingest.process(items)
    assert sup.ingest.errors == 1
    assert sup.rejections.summary()["by_field"] == {"cmd_vel:internal": 1}
    ok = [i for i in range(20) if i != 7]
    assert (sup.fleet.cmd_stamp_ns[ok] == T0).all() and sup.fleet.cmd_stamp_ns[7] != T0
    assert sup.fleet.cmd_velocity_mps[ok].tolist() == [[0.5, -0.5, 0.1]] * 19
