"""`RerunSink`: the live rerun view for `fleetsafe run --rerun`, a `DecisionSink`.

Like the recorder it only enqueues on the service's thread; a daemon thread logs to rerun
(the same `RerunScene` as `fleetsafe view`). A full queue drops and counts; the view is for
people watching, never evidence. `then` forwards every call to another sink (the recorder),
so the service can attach both.
"""

from __future__ import annotations

import math
import queue
import threading
from collections.abc import Sequence
from typing import Any

import rerun as rr

from replay.rerun_scene import RerunScene
from supervisor.core.capmodel import CapModel
from supervisor.core.decision import DecisionBatch
from supervisor.core.inputs import Detections, Pose
from supervisor.service.sink import DecisionSink, InputKind, InputValue

_STOP = object()


class RerunSink:
    def __init__(
        self,
        model: CapModel | None,
        rec: rr.RecordingStream | None = None,
        then: DecisionSink | None = None,
        queue_max: int = 10_000,
    ) -> None:
        self.rec = rec or rr.RecordingStream("fleetsafe")
        self.scene = RerunScene(self.rec, model)
        self.then = then
        self.dropped = 0
        self.url = ""  # set by serve()
        self._q: queue.Queue[Any] = queue.Queue(maxsize=queue_max)
        self._thread = threading.Thread(target=self._run, name="fleetsafe-rerun", daemon=True)
        self._thread.start()

    @classmethod
    def serve(cls, model: CapModel | None, then: DecisionSink | None = None) -> RerunSink:
        """Serve the live view over gRPC; prints nothing, `url` says where."""
        sink = cls(model, then=then)
        sink.url = rr.serve_grpc(recording=sink.rec)
        return sink

    def health(self) -> dict[str, object]:
        inner = self.then.health() if self.then is not None else {"kind": "none"}
        return {"kind": "rerun", "url": self.url, "dropped": self.dropped, "then": inner}

    def _put(self, item: Any) -> None:
        try:
            self._q.put_nowait(item)
        except queue.Full:
            self.dropped += 1

    def on_input(self, kind: InputKind, key: str, recv_ns: int, value: InputValue) -> None:
        if isinstance(value, Pose | Detections):
            self._put((recv_ns, value))
        if self.then is not None:
            self.then.on_input(kind, key, recv_ns, value)

    def on_decisions(
        self,
        batch: DecisionBatch,
        drone_indices: Sequence[int],
        reasons: Sequence[str] | None = None,
    ) -> None:
        self._put((batch, tuple(drone_indices)))
        if self.then is not None:
            self.then.on_decisions(batch, drone_indices, reasons)

    def close(self) -> None:
        self._q.put(_STOP)
        self._thread.join(timeout=10.0)
        self.rec.flush()
        if self.then is not None:
            self.then.close()

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is _STOP:
                return
            a, b = item
            if isinstance(a, DecisionBatch):
                for i in b:
                    v = a.limited_velocity_mps[i]
                    out = math.sqrt(float(v[0] ** 2 + v[1] ** 2 + v[2] ** 2))
                    self.scene.on_decision(
                        a.now_ns,
                        a.drone_ids[i],
                        float(a.cap_mps[i]),
                        out,
                        float(a.nearest_distance_m[i]),
                    )
            elif isinstance(b, Pose):
                self.scene.on_pose(a, b)
            elif isinstance(b, Detections):
                self.scene.on_detections(a, b)
