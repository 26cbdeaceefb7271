"""The MCAP compliance recorder: every input and decision, off the hot path, hash-chained.

`Recorder` (recorder.py) implements the service's `DecisionSink`; `RecorderConfig` (config.py)
is its configuration; `SessionInfo` (session.py) is what it records about the session;
`open_sink(fleet_config)` (service_hook.py) builds all three from a fleet config.
"""

from __future__ import annotations

from typing import Any


def open_sink(fleet_config: Any, loaded: Any = None, clock: Any = None) -> Any:
    from supervisor.recording.service_hook import open_sink as _open

    return _open(fleet_config, loaded, clock)
