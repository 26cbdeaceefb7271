"""Kept for `replay/rerun_scene.py`, which imports `speed_colour` from here; the audit's charts are
drawn by `profiles.chart`. Delete this module once that import names `profiles.chart.scale`."""

from profiles.chart.scale import ramp_colour as speed_colour

__all__ = ["speed_colour"]
