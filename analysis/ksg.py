"""The KSG estimator's former import path: it lives in `analysis.mi.ksg` (re-exported here unchanged)."""

from analysis.mi.ksg import __all__, ksg_mutual_information, prepare  # noqa: F401
