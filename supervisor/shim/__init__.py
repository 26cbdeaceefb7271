"""The drone-side shim: watchdog, command authentication and autopilot adapters.

Standard library and zenoh only; nothing else of fleetsafe (see docs/shim.md). This
__init__ imports nothing so that `supervisor.shim.envelope` can be used by the supervisor without
pulling in zenoh, and on the drone without pulling in the supervisor.
"""
