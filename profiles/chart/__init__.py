"""Self-contained inline SVG charts for fleetsafe's HTML reports (bench profile and audit).

Here, in `profiles`, because it is the bottom layer: `profiles.trials` and `replay.audit` may both
import it, and `profiles` imports neither `replay` nor `supervisor`. `scale` turns numbers into
axis ranges, ticks and colours; `svg` draws a chart with them.
"""
