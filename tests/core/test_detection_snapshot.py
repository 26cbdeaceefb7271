"""DetectionState.snapshot reuses its fused person arrays between changes: a reused snapshot
must equal one computed from scratch, through frames, refusals, expiry and new sources."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from supervisor.core.inputs import Detections, Person
from supervisor.core.state import DetectionState, PersonSnapshot, Source

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
SOURCES = [Source("cam-a", 300 * MS), Source("cam-b", 100 * MS, ((0, 0), (5, 0), (5, 5)))]


def _frame(rng: np.random.Generator, sid: str, stamp: int) -> Detections:
    people = tuple(
        Person(
            f"{sid}-{j}",
            (float(rng.uniform(-9, 9)), float(rng.uniform(-9, 9)), 0.0),
            velocity_mps=None if rng.random() < 0.5 else (1.0, 0.0, 0.0),
            height_m=None if rng.random() < 0.5 else 1.7,
            position_sigma_m=float(rng.choice([0.0, 0.2])),
        )
        for j in range(int(rng.integers(0, 3)))
    )
    return Detections(sid, stamp, people)


def _same(a: PersonSnapshot, b: PersonSnapshot) -> None:
    for f in dataclasses.fields(PersonSnapshot):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "source_coverage":
            assert len(x) == len(y) and all(
                (p is None and q is None) or np.array_equal(p, q) for p, q in zip(x, y, strict=True)
            )
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), f.name
        else:
            assert x == y, f.name


@pytest.mark.parametrize("seed", range(5))
def test_reused_snapshot_equals_a_fresh_one(seed: int) -> None:
    rng = np.random.default_rng(seed)
    live = DetectionState(SOURCES)
    history: list[tuple[str, object, int]] = []
    now = T0
    reused = 0
    for _ in range(300):
        now += int(rng.integers(0, 80)) * MS
        event = rng.random()
        if event < 0.3:
            sid = str(rng.choice(["cam-a", "cam-b", "drone-eye"]))
            frame = _frame(rng, sid, now - int(rng.integers(0, 50)) * MS)
            live.apply(frame, now)
            history.append(("apply", frame, now))
        elif event < 0.35:
            sid = str(rng.choice(["cam-a", "cam-b"]))
            live.reject(sid)
            history.append(("reject", sid, now))
        before = live._fused
        got = live.snapshot(now)
        reused += before is not None and live._fused is before
        fresh = DetectionState(SOURCES)
        for kind, value, recv in history:
            if kind == "apply":
                fresh.apply(value, recv)  # type: ignore[arg-type]
            else:
                fresh.reject(value)  # type: ignore[arg-type]
        _same(got, fresh.snapshot(now))
    assert reused > 50  # the reuse path was exercised, not only recomputation


def test_shared_arrays_are_read_only() -> None:
    det = DetectionState(SOURCES)
    det.apply(Detections("cam-a", T0, (Person("p", (1.0, 2.0, 0.0)),)), T0)
    snap = det.snapshot(T0)
    with pytest.raises(ValueError):
        snap.position_m[0, 0] = 5.0
    assert det.snapshot(T0 + MS).position_m is snap.position_m
