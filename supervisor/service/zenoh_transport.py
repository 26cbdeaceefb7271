"""The real transport: one zenoh session, configured from the fleet config's `[zenoh]`.

Routes (docs/zenoh-fanout.md, `fleetsafe bench fanout`): zenoh caches the route of a key that
has a resource in the session's routing tables, and recomputes the route of any other key for
every message, walking every sibling resource. A supervisor receives two input keys per drone
and publishes two output keys per drone, and per-drone clients (the shim) subscribe to theirs,
so with N drones every uncached message walks ~2N siblings: at 1,000 drones that passed on 4-9 %
of the offered 50,000 msg/s, whichever way the outputs were put. What passes all of it is both
halves cached: declared publishers for the outputs (`publisher`), and a declared key expression
held for the session's lifetime for every input key the service expects (`expect`, called with
every configured drone's pose and command keys).

Inputs: a subscription with `ring` > 0 (the fleet's poses, commands and detections) goes into
a zenoh `RingChannel` of that many samples, never into a callback on zenoh's receive thread.
The receive thread then never waits for Python's interpreter: under overload it keeps reading
the network and the ring drops the oldest samples, with no Python work, so what the service
sees stays fresh instead of queueing in socket buffers for seconds (with direct callbacks, a
busy decision loop made the receive thread wait for the interpreter per sample, and every
drone's pose went stale behind the backlog). The rings are drained by `poll`, on the thread
that calls it: the supervisor's decision loop, before each iteration (see `_Rings`). Other
subscriptions (control, per-drone keys) keep direct callbacks.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Iterable
from typing import Any

import zenoh

from supervisor.service.config import ZenohConfig
from supervisor.service.transport import AttachedCallback, AttachedPut, Callback, Put
from supervisor.zenoh_session import open_session

JSON = zenoh.Encoding.APPLICATION_JSON
CDR = zenoh.Encoding.APPLICATION_CDR
Many = Callable[[list[tuple[str, bytes]]], None]  # a ring's pass of (key, payload), in order


def zenoh_config(cfg: ZenohConfig) -> zenoh.Config:
    conf = zenoh.Config.from_file(str(cfg.config_file)) if cfg.config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    conf.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast_scouting))
    return conf


log = logging.getLogger("fleetsafe.transport")


class _Rings:
    """The ring subscriptions, drained by `poll` on the caller's thread.

    Why not a thread of their own: every zenoh `put` releases the interpreter, and a pump
    thread with work waiting took it at each of the decision loop's puts, so the loop's
    publishing waited behind the pump once per limited command (up to the interpreter's 5 ms
    switch interval each), and the two threads handed the interpreter back and forth per
    message. Drained by the loop itself, each iteration's inputs are taken in one pass and its
    outputs published without a switch (docs/service.md, "What the service does at scale").

    Each pass takes what every ring holds, later rings first, and delivers it earlier rings
    first. Subscriptions are declared in priority order (poses before commands), and zenoh
    fills the rings in arrival order, so a pose that arrived before a command is delivered
    before it: the commands taken in a pass were all in their ring before the poses were taken
    from theirs.

    Of several samples on one key in a pass only the newest is delivered (the inbox would keep
    only it anyway): the others are counted in `superseded`, never copied or decoded."""

    def __init__(self) -> None:
        # (subscriber, callback, its `many` or None, the subscription's key expression)
        self.rings: list[tuple[Any, Callback, Many | None, str]] = []
        # per subscription's key expression, the samples not delivered: a newer one on their
        # key was in the same pass
        self.superseded: dict[str, int] = {}

    def add(self, subscriber: Any, callback: Callback, key_expr: str) -> None:
        # a callback with `many` (inbox.RingCallback) takes a whole pass in one call
        self.rings.append((subscriber, callback, getattr(callback, "many", None), key_expr))
        self.superseded.setdefault(key_expr, 0)

    def _newest(self, samples: list[zenoh.Sample], key_expr: str) -> list[tuple[str, zenoh.Sample]]:
        """The newest sample per key, in arrival order. What it pays for: under overload most
        of a pass is superseded samples (at 1,000 drones 87 % of the commands received), and
        each cost the loop thread ~5 µs of callback and inbox work before the inbox dropped
        it anyway; here it costs reading its key (~0.8 µs with taking it from the ring)."""
        if len(samples) == 1:
            return [(str(samples[0].key_expr), samples[0])]
        seen: set[str] = set()
        newest: list[tuple[str, zenoh.Sample]] = []
        for sample in reversed(samples):
            key = str(sample.key_expr)
            if key not in seen:
                seen.add(key)
                newest.append((key, sample))
        self.superseded[key_expr] += len(samples) - len(newest)
        newest.reverse()
        return newest

    def poll(self) -> int:
        taken: list[tuple[Callback, Many | None, str, list[zenoh.Sample]]] = []
        for sub, callback, many, key_expr in reversed(self.rings):
            samples = []
            try:
                while (sample := sub.try_recv()) is not None:
                    samples.append(sample)
            except zenoh.ZError:  # undeclared while closing
                return 0
            if samples:
                taken.append((callback, many, key_expr, samples))
        n = 0
        for callback, many, key_expr, samples in reversed(taken):
            newest = self._newest(samples, key_expr)
            n += len(newest)
            if many is not None:
                self._deliver_many(many, newest)
                continue
            for key, sample in newest:
                try:
                    callback(key, sample.payload.to_bytes())
                except Exception:  # a callback must never stop the others
                    log.exception("input callback failed on %s", key)
        return n

    @staticmethod
    def _deliver_many(many: Many, newest: list[tuple[str, zenoh.Sample]]) -> None:
        inputs = []
        for key, sample in newest:
            try:
                inputs.append((key, sample.payload.to_bytes()))
            except Exception:  # one bad sample never stops the others
                log.exception("input sample unreadable on %s", key)
        try:
            many(inputs)
        except Exception:
            log.exception("input callback failed on %d samples", len(inputs))


class ZenohTransport:
    def __init__(
        self, cfg: ZenohConfig | None = None, session: zenoh.Session | None = None
    ) -> None:
        """A session opened from `cfg`, or `session`, opened by the caller; `close` closes it."""
        if session is None:
            if cfg is None:
                raise ValueError("ZenohTransport needs a config or a session")
            session = open_session(zenoh_config(cfg))
        self.session = session
        self._entities: list[Any] = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._expected: dict[str, zenoh.KeyExpr] = {}
        self._rings = _Rings()

    def expect(self, keys: Iterable[str]) -> None:
        """Declare the key expression of every key in `keys` and hold it: inputs on these keys
        then take zenoh's cached route (see the module docstring)."""
        for key in keys:
            if key not in self._expected:
                self._expected[key] = self.session.declare_keyexpr(key)

    def subscribe(self, key_expr: str, callback: Callback, ring: int = 0) -> None:
        if ring > 0:
            sub = self.session.declare_subscriber(key_expr, zenoh.handlers.RingChannel(ring))
            self._entities.append(sub)
            self._rings.add(sub, callback, key_expr)
            return

        def on_sample(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.payload.to_bytes())

        # Direct (not indirect) callbacks: run on zenoh's receive thread, so inputs from one
        # link keep their order across subscribers (a pose published before its command is
        # ingested before it), and there is no thread hop. They only enqueue.
        handler = zenoh.handlers.Callback(on_sample, indirect=False)
        self._entities.append(self.session.declare_subscriber(key_expr, handler))

    def poll(self) -> int:
        """Deliver what the ring subscriptions hold to their callbacks, on this thread: per key
        the newest sample of the pass."""
        return self._rings.poll()

    @property
    def superseded(self) -> dict[str, int]:
        """Per ring subscription (its key expression), the samples never delivered: a newer one
        on the same key came in the same pass."""
        return dict(self._rings.superseded)

    def subscribe_attached(self, key_expr: str, callback: AttachedCallback) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            att = sample.attachment
            callback(
                str(sample.key_expr),
                sample.payload.to_bytes(),
                None if att is None else att.to_bytes(),
            )

        handler = zenoh.handlers.Callback(on_sample, indirect=False)
        self._entities.append(self.session.declare_subscriber(key_expr, handler))

    def attached_publisher(self, key: str) -> AttachedPut:
        """rmw_zenoh sets no encoding ("all keys are CDR"); fleetsafe says application/cdr."""
        self.publisher(key, cdr=True)
        pub = self._publishers[key]

        def put_attached(payload: bytes, attachment: bytes) -> None:
            pub.put(payload, attachment=attachment)

        return put_attached

    def session_id(self) -> str:
        return str(self.session.info.zid())

    def publisher(self, key: str, cdr: bool = False) -> Put:
        pub = self._publishers.get(key)
        if pub is None:
            # DROP: a link that stops reading (a frozen dashboard) has its share shed, and the
            # loop goes on serving everyone; BLOCK stalled every drone's commands for 3.3 s
            # (tests/faults/test_frozen_consumer.py, docs/service.md "Behaviour")
            pub = self.session.declare_publisher(
                key,
                encoding=CDR if cdr else JSON,
                congestion_control=zenoh.CongestionControl.DROP,
            )
            self._publishers[key] = pub
        return pub.put

    def queryable(self, key: str, reply: Callable[[], bytes]) -> None:
        def on_query(query: zenoh.Query) -> None:
            query.reply(key, reply(), encoding=JSON)

        self._entities.append(self.session.declare_queryable(key, on_query))

    def query(self, selector: str, callback: Callback, timeout_s: float = 2.0) -> None:
        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                callback(str(reply.ok.key_expr), reply.ok.payload.to_bytes())

        self.session.get(selector, on_reply, timeout=timeout_s)

    def liveliness_token(self, key: str) -> None:
        self._entities.append(self.session.liveliness().declare_token(key))

    def close(self) -> None:
        for e in self._entities:
            e.undeclare()
        for p in self._publishers.values():
            p.undeclare()
        for k in self._expected.values():
            self.session.undeclare(k)
        self._entities.clear()
        self._publishers.clear()
        self._expected.clear()
        self.session.close()
