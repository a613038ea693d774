"""The nesting check: an estimate of I(superset; Y) below a subset's beyond both intervals is bias, not information.

The sensor sets nest (`both` holds every key of `angles` and of `imu`), so by the data-processing inequality
the true I(both; Y) >= max(I(angles; Y), I(imu; Y)). An estimator that puts `both` below one of its parts with
intervals that do not overlap is biased there (KSG and the binned estimators lose more in more dimensions),
and its numbers of that (robot, level, target) cell rank nothing. `nesting_status` says so for one cell and
one estimator; `NESTED` says which sets nest in which.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

# superset -> the subsets it contains (flexsuite.sensors: "both" is the union of "angles" and "imu")
NESTED: Mapping[str, tuple[str, ...]] = {"both": ("angles", "imu")}

HOLDS, WITHIN, VIOLATED, UNKNOWN = "holds", "within intervals", "violated", "not checked"


BIASED = "the estimate is biased here and ranks nothing"
LOOSE = "the bound is loose here (its decoder did worse on the superset) and ranks nothing"


def nesting_status(values: Mapping[str, tuple[float, float, float]],
                   nested: Mapping[str, tuple[str, ...]] = NESTED, lower_bound: bool = False) -> tuple[str, str]:
    """(status, text) of the nesting check for one cell and one estimator.

    Args:
      values: sensor set -> (estimate, ci_low, ci_high) in bits; a NaN or missing interval counts as the
        estimate itself (no interval).
      nested: superset -> its subsets.
      lower_bound: the numbers are lower bounds (the decoder bound), not estimates: a violation says the bound
        is loose there, not biased (a bound holds whatever its decoder; a worse decoder only loosens it).

    Returns:
      ``("violated", "both < angles beyond both intervals")`` where some superset's interval lies wholly below
      a subset's (the estimate is biased there, or a bound loose there, and ranks nothing), else
      ``("within intervals", ...)`` where a superset's estimate is below a subset's but the intervals
      overlap, ``("holds", "")`` where every superset is at least each of its subsets, ``("not checked", "")``
      where no superset and subset are both present.
    """
    def bounds(name: str) -> tuple[float, float, float]:
        est, lo, hi = values[name]
        lo = est if lo is None or math.isnan(lo) else lo
        hi = est if hi is None or math.isnan(hi) else hi
        return est, lo, hi

    present = [(sup, sub) for sup, subs in nested.items() for sub in subs
               if sup in values and sub in values and not math.isnan(values[sup][0]) and not math.isnan(values[sub][0])]
    if not present:
        return UNKNOWN, ""
    violated, within = [], []
    for sup, sub in present:
        (e_sup, _, hi_sup), (e_sub, lo_sub, _) = bounds(sup), bounds(sub)
        if hi_sup < lo_sub:
            violated.append(f"{sup} < {sub}")
        elif e_sup < e_sub:
            within.append(f"{sup} < {sub}")
    if violated:
        return VIOLATED, ", ".join(violated) + " beyond both intervals: " + (LOOSE if lower_bound else BIASED)
    if within:
        return WITHIN, ", ".join(within) + " within the intervals"
    return HOLDS, ""
