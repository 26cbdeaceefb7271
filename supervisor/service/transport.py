"""The transport the service talks through, and an in-memory one for unit tests.

`ZenohTransport` (zenoh_transport.py) is the real one. Callbacks receive (key, payload) and run
on the transport's own threads: they must only enqueue.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from typing import Protocol

Callback = Callable[[str, bytes], None]
Put = Callable[[bytes], None]
# rmw_zenoh samples carry an attachment (sequence, source time, publisher GID)
AttachedCallback = Callable[[str, bytes, bytes | None], None]  # key, payload, attachment
AttachedPut = Callable[[bytes, bytes], None]  # payload, attachment


class Transport(Protocol):
    def subscribe(self, key_expr: str, callback: Callback, ring: int = 0) -> None:
        """Deliver every sample on `key_expr` to `callback`. `ring` > 0 marks a high-rate stream
        where only the newest samples matter: the transport may hold at most `ring` samples
        waiting, drop the oldest of them under overload, and deliver them only when `poll` is
        called (see ZenohTransport)."""
        ...

    def poll(self) -> int:
        """Deliver the samples that ring subscriptions hold to their callbacks, on the calling
        thread; how many. A transport that delivers at once has none and returns 0. It may
        deliver only the newest of several samples on one key, counting the others in
        `superseded`."""
        ...

    @property
    def superseded(self) -> dict[str, int]:
        """Per ring subscription (its key expression), the samples `poll` did not deliver
        because a newer one on their key came with them."""
        ...

    def publisher(self, key: str, cdr: bool = False) -> Put:
        """A function publishing on `key` (declared once, reused per message); `cdr` marks
        ROS 2 payloads (application/cdr) rather than JSON."""
        ...

    def subscribe_attached(self, key_expr: str, callback: AttachedCallback) -> None:
        """As `subscribe` with direct callbacks, each sample with its attachment (or None)."""
        ...

    def attached_publisher(self, key: str) -> AttachedPut:
        """A CDR publisher on `key` whose every sample carries the attachment given with it."""
        ...

    def session_id(self) -> str:
        """This session's zenoh id as rmw_zenoh writes it in liveliness tokens."""
        ...

    def expect(self, keys: Iterable[str]) -> None:
        """The exact keys inputs will arrive on (wildcard subscriptions cover them): a
        transport may prepare for them (zenoh: declared key expressions, cached routes)."""
        ...

    def queryable(self, key: str, reply: Callable[[], bytes]) -> None: ...

    def query(self, selector: str, callback: Callback, timeout_s: float = 2.0) -> None:
        """Ask every queryable matching `selector`; `callback(key, payload)` per reply, later,
        on the transport's thread (never blocks the caller)."""
        ...

    def liveliness_token(self, key: str) -> None: ...

    def close(self) -> None: ...


def key_matches(key_expr: str, key: str) -> bool:
    """Zenoh's `*` (one chunk) and `**` (any chunks) for the in-memory bus."""
    pat, parts = key_expr.split("/"), key.split("/")

    def match(i: int, j: int) -> bool:
        if i == len(pat):
            return j == len(parts)
        if pat[i] == "**":
            return any(match(i + 1, k) for k in range(j, len(parts) + 1))
        if j == len(parts):
            return False
        return (pat[i] == "*" or pat[i] == parts[j]) and match(i + 1, j + 1)

    return match(0, 0)


class Bus:
    """What in-memory transports share: subscriptions, queryables and tokens."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.subs: list[tuple[str, Callback]] = []
        self.attached_subs: list[tuple[str, AttachedCallback]] = []
        self.queryables: dict[str, Callable[[], bytes]] = {}
        self.tokens: set[str] = set()

    def put(self, key: str, payload: bytes, attachment: bytes | None = None) -> None:
        with self.lock:
            subs = [cb for expr, cb in self.subs if key_matches(expr, key)]
            attached = [cb for expr, cb in self.attached_subs if key_matches(expr, key)]
        for cb in subs:
            cb(key, payload)
        for acb in attached:
            acb(key, payload, attachment)

    def get(self, key: str) -> bytes | None:
        reply = self.queryables.get(key)
        return None if reply is None else reply()


class InMemoryTransport:
    """Delivers synchronously on the publisher's thread, like a zero-latency network."""

    def __init__(self, bus: Bus | None = None) -> None:
        self.bus = bus or Bus()
        self._mine: list[tuple[str, Callback]] = []
        self._mine_attached: list[tuple[str, AttachedCallback]] = []
        self._tokens: list[str] = []
        self._queryables: list[str] = []

    def subscribe(self, key_expr: str, callback: Callback, ring: int = 0) -> None:
        with self.bus.lock:
            self.bus.subs.append((key_expr, callback))
        self._mine.append((key_expr, callback))

    def poll(self) -> int:
        return 0  # every sample was delivered on its publisher's thread

    @property
    def superseded(self) -> dict[str, int]:
        return {}  # nothing waits, so nothing is superseded here

    def subscribe_attached(self, key_expr: str, callback: AttachedCallback) -> None:
        with self.bus.lock:
            self.bus.attached_subs.append((key_expr, callback))
        self._mine_attached.append((key_expr, callback))

    def publisher(self, key: str, cdr: bool = False) -> Put:
        bus = self.bus
        return lambda payload: bus.put(key, payload)

    def attached_publisher(self, key: str) -> AttachedPut:
        bus = self.bus
        return lambda payload, attachment: bus.put(key, payload, attachment)

    def session_id(self) -> str:
        return f"{id(self):x}"

    def expect(self, keys: Iterable[str]) -> None:
        return None

    def queryable(self, key: str, reply: Callable[[], bytes]) -> None:
        self.bus.queryables[key] = reply
        self._queryables.append(key)

    def query(self, selector: str, callback: Callback, timeout_s: float = 2.0) -> None:
        replies = [(k, r) for k, r in list(self.bus.queryables.items()) if key_matches(selector, k)]
        for key, reply in replies:
            callback(key, reply())

    def liveliness_token(self, key: str) -> None:
        self.bus.tokens.add(key)
        self._tokens.append(key)

    def close(self) -> None:
        with self.bus.lock:
            self.bus.subs = [s for s in self.bus.subs if s not in self._mine]
            self.bus.attached_subs = [
                s for s in self.bus.attached_subs if s not in self._mine_attached
            ]
        for k in self._tokens:
            self.bus.tokens.discard(k)
        for k in self._queryables:
            self.bus.queryables.pop(k, None)
        self._mine.clear()
        self._mine_attached.clear()
