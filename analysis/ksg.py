"""The KSG estimator's former import path: it lives in `analysis.mi.ksg` (re-exported here unchanged)."""

from analysis.mi.ksg import ksg_mutual_information, prepare

__all__ = ["ksg_mutual_information", "prepare"]
