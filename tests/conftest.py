"""Suite-wide settings.

Hypothesis profiles: `ci` (the default) is derandomized, so every run of README's test command
draws the same examples and a failure reproduces, with more examples than Hypothesis's default;
`dev` draws fresh seeds for exploring (`HYPOTHESIS_PROFILE=dev python -m pytest ...`).
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    max_examples=300,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.register_profile("dev", max_examples=1000, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# `fleetsafe caps` caches cards (profiles.card_cache): the suite's subprocesses write theirs to a
# directory of their own, never to the user's ~/.cache.
if "FLEETSAFE_CACHE_DIR" not in os.environ:
    import tempfile

    os.environ["FLEETSAFE_CACHE_DIR"] = tempfile.mkdtemp(prefix="fleetsafe-test-cache-")
