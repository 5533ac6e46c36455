"""Colours shared by plan.png and plan.html, so one UAV has one colour everywhere.

Red is left out of the UAV colours: it marks ground that is not covered.
"""
from __future__ import annotations

# matplotlib's tab10 without its red (#d62728)
UAV_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
               "#bcbd22", "#17becf"]
UNCOVERED_COLOUR = "#e00000"
AREA_EDGE = "#1b5e20"
AREA_FILL = "#c8e6c9"
NO_FLY_COLOUR = "#b71c1c"


def uav_colour(k: int) -> str:
    """Colour of the k-th UAV (0-based)."""
    return UAV_COLOURS[k % len(UAV_COLOURS)]
