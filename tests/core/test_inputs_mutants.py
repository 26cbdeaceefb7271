"""What a refused payload does to the state (`supervisor.core.inputs.rejection_effect`), the
rule the service applies and the recorder's snapshot and the replay repeat.

Found by mutation testing (docs/mutation.md, "the stop envelope, the audit and the remaining core
modules"): the rule was reached only through recorded logs, where every refusal carried its
kind, so no selected test failed when the placing by key or the refused-key case changed.
"""

from __future__ import annotations

from supervisor.core.inputs import Rejected, rejection_effect

POSE_KEY = "fleetsafe/drones/d1/pose"
CMD_KEY = "fleetsafe/drones/d1/cmd_vel"
DET_KEY = "fleetsafe/detections/cam1"


def test_a_refusal_with_its_kind_marks_that_input_of_its_drone_or_source() -> None:
    assert rejection_effect(Rejected(POSE_KEY, "d1", None, "pose: position_m: not finite")) == (
        "pose", "d1", "position_m: not finite",
    )  # fmt: skip
    assert rejection_effect(Rejected(CMD_KEY, "d1", None, "cmd_vel: stamp_ns: missing")) == (
        "cmd_vel", "d1", "stamp_ns: missing",
    )  # fmt: skip
    assert rejection_effect(Rejected(DET_KEY, None, "cam1", "detections: persons: bad")) == (
        "detections", "cam1", "persons: bad",
    )  # fmt: skip


def test_a_refusal_without_a_kind_is_placed_by_its_key() -> None:
    assert rejection_effect(Rejected(POSE_KEY, "d1", None, "truncated")) == (
        "pose", "d1", "truncated",
    )  # fmt: skip
    assert rejection_effect(Rejected(DET_KEY, None, "cam1", "truncated")) == (
        "detections", "cam1", "truncated",
    )  # fmt: skip
    assert rejection_effect(Rejected(CMD_KEY, "d1", None, "truncated")) == (
        "cmd_vel", "d1", "truncated",
    )  # fmt: skip
    # "pose:" without the space is not a kind prefix
    assert rejection_effect(Rejected(CMD_KEY, "d1", None, "pose:x")) == ("cmd_vel", "d1", "pose:x")


def test_a_refused_key_changes_no_state() -> None:
    assert rejection_effect(Rejected(POSE_KEY, "d9", None, "pose: key: unknown drone")) is None
    assert rejection_effect(Rejected(DET_KEY, None, None, "key: bad source id")) is None
    # no drone (or source) to mark
    assert rejection_effect(Rejected(POSE_KEY, None, None, "pose: position_m: not finite")) is None
    assert rejection_effect(Rejected(DET_KEY, None, None, "detections: persons: bad")) is None
    # a detections refusal marks its source, not a drone the key does not name
    assert rejection_effect(Rejected(DET_KEY, "d1", None, "detections: persons: bad")) is None
