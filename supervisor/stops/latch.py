"""The stop latch: which stops are active, and what each drone must do because of them.

A stop has a scope (the whole fleet, one zone, or one drone) and an action (`hold`: hover in
place; `land`: descend at a bounded speed to the floor). It is latched: it stays active until a
release for the *same* scope (kind and target) stamped at or after it. A release never releases
a narrower or a different scope: releasing the fleet leaves every zone and drone stop active.
Several stops add up and the most restrictive wins (`land` over `hold`).

Zone membership is evaluated on every call from the drone's current position, so a drone that
enters a stopped zone after the stop holds as soon as it is inside; a drone whose position is
unknown is taken to be inside every stopped zone (the conservative answer).

Pure: no clock, no I/O, standard library only (the shim loads it on the drone). Times are
parameters: `stamp_ns` values are the signer's wall clock (Unix ns).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

FLEET = "fleet"
ZONE = "zone"
DRONE = "drone"
SCOPE_KINDS = (FLEET, ZONE, DRONE)
HOLD = "hold"
LAND = "land"
ACTIONS = (HOLD, LAND)
_SEVERITY = {HOLD: 1, LAND: 2}  # the most restrictive action wins

# Land: descend at this speed until the drone is this close to the floor (z = 0), then hold.
LAND_SPEED_MPS = 0.3
TOUCHDOWN_M = 0.05

XY = tuple[float, float]
MAX_RELEASED = 10_000  # released stop ids remembered (a replay of an older one latches again)


@dataclass(frozen=True, slots=True)
class Scope:
    """What a stop covers. A zone scope carries its polygon and height band (the stop message
    does, so that a shim needs no facility map of its own); equality is by kind and target. A
    zone without a polygon only names the zone (a release's scope); it covers every drone."""

    kind: str  # FLEET, ZONE or DRONE
    target: str = ""  # "" for the fleet, the zone id, or the drone id
    polygon: tuple[XY, ...] = field(default=(), compare=False)
    z_m: tuple[float, float] = field(default=(float("-inf"), float("inf")), compare=False)

    def __post_init__(self) -> None:
        if self.kind not in SCOPE_KINDS:
            raise ValueError(f"scope kind {self.kind!r}: one of {', '.join(SCOPE_KINDS)}")
        if (self.kind == FLEET) != (self.target == ""):
            raise ValueError(f"scope {self.kind}: target {self.target!r}")
        if self.kind == ZONE and 0 < len(self.polygon) < 3:
            raise ValueError(f"zone {self.target!r}: a polygon needs at least 3 vertices")

    @property
    def key(self) -> tuple[str, str]:
        return (self.kind, self.target)

    @property
    def label(self) -> str:
        return FLEET if self.kind == FLEET else f"{self.kind} {self.target}"

    def covers(self, drone_id: str, position_m: Sequence[float] | None) -> bool:
        """Whether a drone with this id at this position (None: unknown) is in scope."""
        if self.kind == FLEET:
            return True
        if self.kind == DRONE:
            return drone_id == self.target
        if position_m is None or not self.polygon:
            return True
        x, y, z = float(position_m[0]), float(position_m[1]), float(position_m[2])
        if not (x == x and y == y and z == z):  # NaN: unknown
            return True
        return self.z_m[0] <= z <= self.z_m[1] and inside_polygon(x, y, self.polygon)


def inside_polygon(x: float, y: float, polygon: Sequence[XY]) -> bool:
    """Even-odd rule (ray cast towards +x)."""
    inside = False
    n = len(polygon)
    for i in range(n):
        x0, y0 = polygon[i]
        x1, y1 = polygon[(i + 1) % n]
        if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
            inside = not inside
    return inside


@dataclass(frozen=True, slots=True)
class Stop:
    stop_id: str
    scope: Scope
    action: str  # HOLD or LAND
    reason: str
    operator_id: str
    stamp_ns: int
    payload: bytes = field(default=b"", compare=False, repr=False)  # the signed message, if any

    def __post_init__(self) -> None:
        if self.action not in ACTIONS:
            raise ValueError(f"stop action {self.action!r}: one of {', '.join(ACTIONS)}")

    @property
    def label(self) -> str:
        return f"{self.stop_id} ({self.action} {self.scope.label}, by {self.operator_id})"


@dataclass(frozen=True, slots=True)
class Release:
    scope: Scope
    reason: str
    operator_id: str
    stamp_ns: int


@dataclass(frozen=True, slots=True)
class Binding:
    """What the stops require of one drone: the winning action and every stop that applies."""

    action: str
    stops: tuple[Stop, ...]

    @property
    def winner(self) -> Stop:
        """The stop named in the decision: the most restrictive, then the oldest."""
        return min(self.stops, key=lambda s: (-_SEVERITY[s.action], s.stamp_ns, s.stop_id))


class StopLatch:
    """The active stops, and the ids of those released (so a replayed stop stays dead).

    A stop is never dropped for its stamp: an operator's clock behind another's must not make
    a new stop look old. Only a stop whose own id was released is refused again."""

    def __init__(self) -> None:
        self.stops: dict[str, Stop] = {}
        self.released: OrderedDict[str, None] = OrderedDict()  # the newest MAX_RELEASED ids

    def __len__(self) -> int:
        return len(self.stops)

    def apply(self, stop: Stop) -> bool:
        """Latch `stop`; False if it is already latched or was released before."""
        if stop.stop_id in self.stops or stop.stop_id in self.released:
            return False
        self.stops[stop.stop_id] = stop
        return True

    def release(self, release: Release) -> list[Stop]:
        """Release every stop of exactly `release.scope` stamped at or before it."""
        key = release.scope.key
        gone = [
            s for s in self.stops.values() if s.scope.key == key and s.stamp_ns <= release.stamp_ns
        ]
        for s in gone:
            del self.stops[s.stop_id]
            self.released[s.stop_id] = None
        while len(self.released) > MAX_RELEASED:
            self.released.popitem(last=False)
        return gone

    def active(self) -> list[Stop]:
        return sorted(self.stops.values(), key=lambda s: (s.stamp_ns, s.stop_id))

    def binding(self, drone_id: str, position_m: Sequence[float] | None) -> Binding | None:
        """The stops that apply to this drone now (None: it may fly)."""
        return binding_of(self.stops.values(), drone_id, position_m)


def binding_of(
    stops: Iterable[Stop], drone_id: str, position_m: Sequence[float] | None
) -> Binding | None:
    applying = tuple(s for s in stops if s.scope.covers(drone_id, position_m))
    if not applying:
        return None
    action = max((s.action for s in applying), key=_SEVERITY.__getitem__)
    return Binding(action, applying)


def land_velocity_mps(
    altitude_m: float | None, land_speed_mps: float = LAND_SPEED_MPS
) -> tuple[float, float, float]:
    """The land setpoint: straight down at `land_speed_mps`, zero once at the floor.

    An unknown altitude keeps descending: the autopilot's touchdown detection ends it."""
    if altitude_m is not None and altitude_m == altitude_m and altitude_m <= TOUCHDOWN_M:
        return (0.0, 0.0, 0.0)
    return (0.0, 0.0, -land_speed_mps)
