"""The pure core: state arrays, profiles, policy and `now_ns` in; decisions out.

No zenoh, MCAP, rerun or clock reads in here. The service and replay drive the same functions,
one with wall time, the other with log time.
"""
