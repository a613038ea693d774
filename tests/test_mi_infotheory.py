"""analysis.mi reproduces infotheory's InfoTools numbers (same bins, same shifts) to 1e-9.

infotheory is a test-only dependency (``pip install infotheory==1.0.01``); it runs in a subprocess through
``benchmarks/infotheory_ref.py`` (a ctypes.PyDLL workaround of its crash on Python 3.10+, explained there).
"""

from __future__ import annotations

import numpy as np
import pytest

from analysis.mi import ash_entropy, ash_mutual_information
from benchmarks.infotheory_ref import reference_values, unavailable_reason

_reason = unavailable_reason()
pytestmark = pytest.mark.skipif(_reason is not None, reason=f"infotheory reference unavailable: {_reason}")

# (dx, dy, bins, nreps, n): several dims, bins and shifts, including the paper's 50 bins with nreps 1 and 3.
SETTINGS = [
    (1, 1, 10, 0, 600),
    (1, 1, 10, 1, 600),
    (1, 1, 3, 3, 600),
    (2, 1, 7, 3, 600),
    (2, 2, 5, 2, 600),
    (3, 3, 50, 3, 500),
    (4, 2, 50, 1, 500),
    (4, 2, 25, 3, 500),
    (1, 3, 13, 4, 400),
]


def _data(dx, dy, n, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, dx))
    y = np.tanh(x[:, :1]) * np.ones((1, dy)) + 0.5 * rng.normal(size=(n, dy))
    return x, y


@pytest.fixture(scope="module")
def comparisons():
    cases, ours = [], []
    for i, (dx, dy, bins, nreps, n) in enumerate(SETTINGS):
        x, y = _data(dx, dy, n, i)
        cases.append(dict(data=np.hstack([x, y]), var_ids=[0] * dx + [1] * dy, bins=bins, nreps=nreps))
        ours.append(ash_mutual_information(x, y, bins=bins, nreps=nreps))
    # explicit ranges, narrower than the data (outer bins open) and wider
    x, y = _data(2, 1, 500, 99)
    z = np.hstack([x, y])
    for scale in (0.5, 2.0):
        mins, maxs = list(scale * z.min(axis=0)), list(scale * z.max(axis=0))
        cases.append(dict(data=z, var_ids=[0, 0, 1], bins=9, nreps=2, mins=mins, maxs=maxs))
        ours.append(ash_mutual_information(x, y, bins=9, nreps=2, ranges=(mins, maxs)))
    # discrete values sitting on bin boundaries, and entropies
    ints = np.random.default_rng(5).integers(0, 11, size=(400, 2)).astype(float)
    for nreps in (0, 1, 3):
        cases.append(dict(data=ints, var_ids=[0, 1], bins=50, nreps=nreps))
        ours.append(ash_mutual_information(ints[:, 0], ints[:, 1], bins=50, nreps=nreps))
        cases.append(dict(data=ints, var_ids=[0, 0], bins=50, nreps=nreps, kind="entropy"))
        ours.append(ash_entropy(ints, bins=50, nreps=nreps))
    return ours, reference_values(cases, timeout=300)


def test_identical_numbers_to_infotheory(comparisons):
    ours, ref = comparisons
    theirs = [r["value"] for r in ref]
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)
    assert min(theirs) > 0.0  # the cases are not trivially zero


def test_misuse_exits_in_the_subprocess_not_here():
    data = np.random.default_rng(0).normal(size=(10, 2))
    with pytest.raises(RuntimeError, match="exited"):
        # mins of the wrong length: infotheory's C++ calls exit(1)
        reference_values([dict(data=data, var_ids=[0, 1], bins=5, nreps=1, mins=[0.0], maxs=[1.0, 1.0])])
