"""The Fig. 4 figure's former import path: it lives in `analysis.figure` (re-exported here unchanged)."""

from analysis.figure import plot_fig4  # noqa: F401
