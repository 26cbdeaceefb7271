"""Why a decision came out as it did: the binding cap and the flags, as stable codes.

Codes are integers in the decision arrays (cheap to vectorize and to log) and strings on the
wire and in reports. Never renumber: logs store the integers.
"""

from __future__ import annotations

import functools
from enum import IntEnum, IntFlag


class Binding(IntEnum):
    PLATFORM = 0  # the airframe's max speed
    ZONE = 1  # a zone's hard speed limit (0 = no-fly)
    FORCE = 2  # the contact-force cap (near a person)
    SEPARATION = 3  # the separation-distance cap (approaching a person)
    POSE_STALE = 4  # no fresh pose: hover
    POSE_INVALID = 5  # pose malformed or non-finite: hover
    COMMAND_STALE = 6  # no fresh command: zero is sent instead of forwarding an old one
    COMMAND_INVALID = 7  # command malformed or non-finite: zero
    INPUT_NONFINITE = 8  # a non-finite value reached the core (person, pose): hover
    # 9 and 10 are reserved for operator stops (issue 15)
    CLOSING = 11  # the closing-speed cap: the command's component towards a person was limited

    @property
    def label(self) -> str:
        return self.name.lower()

    @property
    def hovers(self) -> bool:
        return self >= Binding.POSE_STALE and self is not Binding.CLOSING


class Flag(IntFlag):
    NONE = 0
    ORIENTATION_EXTRAPOLATED = 1  # tilt beyond the measured impact models: the most severe used
    SPEED_EXTRAPOLATED = 2  # force cap lies outside the restitution fit's measured speed range
    NON_MONOTONIC_FIT = 4  # F(v) is not monotonic; the smallest root was taken
    SOURCE_STALE = 8  # a detection source covering the drone is silent: person assumed anywhere
    NO_SOURCES = 16  # no detection source configured: person assumed anywhere
    REGION_NEAREST_BAND = 32  # altitude outside every body band: the nearest band used
    PERSON_HEIGHT_SCALED = 64  # bands scaled by the nearest person's reported height
    ZONE_OVERRIDE = 128  # a zone's policy override applied
    # the drone already closes on a person faster than the closing model admits (outside its
    # invariant): the command's closing component is removed and its speed held to the cap
    CLOSING_OUTSIDE = 256

    def labels(self) -> list[str]:
        return [f.name.lower() for f in Flag if f and f in self and f.name]


@functools.lru_cache(maxsize=1024)
def flag_labels(bits: int) -> tuple[str, ...]:
    """Names of the set flags; cached (iterating an IntFlag costs ~10 µs per call)."""
    return tuple(Flag(int(bits)).labels())


# The codes as plain ints, for the array code in engine.py and scalar.py (an enum member in a
# numpy expression or a tight loop costs a conversion each time).
B_PLATFORM = int(Binding.PLATFORM)
B_ZONE = int(Binding.ZONE)
B_FORCE = int(Binding.FORCE)
B_SEPARATION = int(Binding.SEPARATION)
B_POSE_STALE = int(Binding.POSE_STALE)
B_POSE_INVALID = int(Binding.POSE_INVALID)
B_COMMAND_STALE = int(Binding.COMMAND_STALE)
B_COMMAND_INVALID = int(Binding.COMMAND_INVALID)
B_INPUT_NONFINITE = int(Binding.INPUT_NONFINITE)
B_CLOSING = int(Binding.CLOSING)
F_ORIENTATION_EXTRAPOLATED = int(Flag.ORIENTATION_EXTRAPOLATED)
F_SPEED_EXTRAPOLATED = int(Flag.SPEED_EXTRAPOLATED)
F_NON_MONOTONIC_FIT = int(Flag.NON_MONOTONIC_FIT)
F_SOURCE_STALE = int(Flag.SOURCE_STALE)
F_NO_SOURCES = int(Flag.NO_SOURCES)
F_REGION_NEAREST_BAND = int(Flag.REGION_NEAREST_BAND)
F_PERSON_HEIGHT_SCALED = int(Flag.PERSON_HEIGHT_SCALED)
F_ZONE_OVERRIDE = int(Flag.ZONE_OVERRIDE)
F_CLOSING_OUTSIDE = int(Flag.CLOSING_OUTSIDE)
