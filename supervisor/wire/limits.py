"""Plausibility ranges for inputs. A value outside them is refused, never clamped.

They are deliberately wide (indoor drones, people): their job is to catch corrupt or unit-
confused payloads (mm for m, deg for rad), not to second-guess a planner.
"""

from __future__ import annotations

MAX_POSITION_M = 10_000.0  # |each coordinate|
MAX_SPEED_MPS = 100.0  # |each velocity component|
MAX_YAW_RATE_RPS = 50.0
QUATERNION_NORM_TOLERANCE = 0.05  # | |q| - 1 | allowed; the core normalizes
MAX_PERSON_HEIGHT_M = 3.0
MAX_POSITION_SIGMA_M = 10.0
MAX_PERSONS_PER_FRAME = 512
MAX_ID_LENGTH = 64
MAX_PAYLOAD_BYTES = 256 * 1024
DEFAULT_MAX_FUTURE_NS = 500_000_000  # a stamp further ahead of arrival than this is refused
