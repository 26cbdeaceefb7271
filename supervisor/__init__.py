"""fleetsafe supervisor: the pure cap core (`supervisor.core`) and its zenoh/MCAP edges.

This package's __init__ stays import-free so that `supervisor.shim` loads on a drone with
nothing but zenoh installed.
"""

__version__ = "0.1.0"
