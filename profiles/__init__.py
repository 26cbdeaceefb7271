"""Airframe profiles, ISO/TS 15066 body regions, facility policy, and the bench toolchain."""
