"""`ShardedTransport`: the service's `Transport`, narrowed to the drones this shard serves.

It wraps any transport (the zenoh one in production) and consults a `ShardMembership` per
message: a drone's inputs (pose, command) reach the service only while this shard serves it, and
its outputs (limited command, caps) leave only then; detections and everything that is not a
drone's always pass. The service needs no change to run as a shard this way.

What this cannot do from outside the service (see docs/deploy.md, "Integration"): the
service still decides for, and tells its recorder it published, rows whose outputs were dropped
here (hovers for drones handed to another shard), so a shard log over-reports such hovers. The
in-service hook, masking rows with `served_mask(now_ns)` before publishing, removes both.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any

from supervisor.core.clock import Clock
from supervisor.deploy.membership import ShardMembership
from supervisor.deploy.shard_subscriptions import ShardSubscriptions
from supervisor.service.transport import Callback, Put, Transport
from supervisor.wire import keys

DroneOf = Callable[[str], str | None]
_PER_DRONE = {keys.ALL_POSES: keys.POSE, keys.ALL_COMMANDS: keys.CMD_VEL}


def drone_resolver(ros_namespaces: Iterable[tuple[str, str]] = ()) -> DroneOf:
    """Key -> drone id for `fleetsafe/drone/<id>/...` and the given (drone id, ROS namespace)."""
    ros: dict[str, str] = {}
    for drone_id, ns in ros_namespaces:
        for key in (keys.ros_odom(ns), keys.ros_cmd_vel(ns), keys.ros_cmd_vel_limited(ns)):
            ros[key] = drone_id

    def drone_of(key: str) -> str | None:
        return keys.drone_id_of(key) or ros.get(key)

    return drone_of


class ShardedTransport:
    def __init__(
        self,
        inner: Transport,
        membership: ShardMembership,
        clock: Clock,
        drone_of: DroneOf,
        subscriptions: ShardSubscriptions | None = None,
    ) -> None:
        """`subscriptions`: subscribe per served drone (the router then sends this shard only
        its drones' inputs) instead of receiving every drone's and dropping the others'."""
        self.inner = inner
        self.membership = membership
        self._clock = clock
        self._drone_of = drone_of
        self.subscriptions = subscriptions
        self.dropped_inputs = 0
        self.dropped_outputs = 0

    def subscribe(self, key_expr: str, callback: Callback, ring: int = 0) -> None:
        """Per-drone subscriptions (when `subscriptions` is set) are the subscriptions' own
        (rings drained by `poll`, or direct callbacks); the others keep the `ring` asked for."""
        serves, now, drone_of = self.membership.serves, self._clock.now_ns, self._drone_of

        def filtered(key: str, payload: bytes) -> None:
            drone = drone_of(key)
            if drone is None or serves(drone, now()):
                callback(key, payload)
            else:
                self.dropped_inputs += 1

        subs = self.subscriptions
        kind = _PER_DRONE.get(key_expr)
        if subs is not None and kind is not None:  # a wildcard over drones: one per drone
            for d in self.membership.drone_ids:
                subs.add(d, keys.drone_key(d, kind), filtered)
        elif subs is not None and drone_of(key_expr) is not None:  # one drone's key (ROS 2)
            subs.add(drone_of(key_expr) or "", key_expr, filtered)
        else:
            self.inner.subscribe(key_expr, filtered, ring)

    def publisher(self, key: str, cdr: bool = False) -> Put:
        put = self.inner.publisher(key, cdr=cdr)
        drone = self._drone_of(key)
        if drone is None:
            return put
        serves, now = self.membership.serves, self._clock.now_ns

        def filtered(payload: bytes) -> None:
            if serves(drone, now()):
                put(payload)
            else:
                self.dropped_outputs += 1

        return filtered

    def expect(self, keys: Iterable[str]) -> None:
        self.inner.expect(keys)

    def poll(self) -> int:
        subs = self.subscriptions
        own = subs.poll() if subs is not None and subs.ring > 0 else 0
        return self.inner.poll() + own

    @property
    def superseded(self) -> dict[str, int]:
        """The inner transport's, with the per-drone rings' under the wildcards they stand for
        (the status counts them as received and superseded)."""
        out = self.inner.superseded
        subs = self.subscriptions
        if subs is not None:
            for kind, wildcard in (("pose", keys.ALL_POSES), ("cmd_vel", keys.ALL_COMMANDS)):
                out[wildcard] = out.get(wildcard, 0) + subs.superseded.get(kind, 0)
        return out

    def queryable(self, key: str, reply: Callable[[], bytes]) -> None:
        self.inner.queryable(key, reply)

    def query(self, selector: str, callback: Callback, timeout_s: float = 2.0) -> None:
        self.inner.query(selector, callback, timeout_s)

    def liveliness_token(self, key: str) -> None:
        self.inner.liveliness_token(key)

    def close(self) -> None:
        self.inner.close()

    def __getattr__(self, name: str) -> Any:  # e.g. `.session` of the zenoh transport
        return getattr(self.inner, name)
