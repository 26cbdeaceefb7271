"""The MCAP compliance recorder: every input and decision, off the hot path, hash-chained.

`Recorder` (recorder.py) implements the service's `DecisionSink`; `RecorderConfig` (config.py)
is its configuration; `SessionInfo` (session.py) is what the service tells it at start-up.
"""
