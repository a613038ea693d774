"""What seeds a flexsuite environment: the one check of ``task_kwargs["random"]`` and the seed range."""

from __future__ import annotations

import numbers

import numpy as np

MAX_SEED = 2**32 - 1  # numpy's RandomState takes integer seeds in [0, 2**32 - 1]


def check_random(random: object) -> int | np.random.RandomState | None:
    """Returns ``random`` if composer can seed an episode stream with it, else raises.

    Valid: an integer seed in [0, 2**32 - 1] (Python or numpy integers), a `np.random.RandomState` (used and
    advanced in place), or None (fresh entropy), as dm_control's ``task_kwargs["random"]``.

    Raises:
      ValueError: for anything else (a bool, a float such as 2.5, a string, a negative integer), naming the
        valid choices.
    """
    if random is None or isinstance(random, np.random.RandomState):
        return random
    valid = (f"valid: an integer seed in [0, {MAX_SEED}], a np.random.RandomState, or None")
    if isinstance(random, bool) or not isinstance(random, numbers.Integral):
        raise ValueError(f"random must be a seed; got {random!r} ({type(random).__name__}); {valid}.")
    if not 0 <= int(random) <= MAX_SEED:
        raise ValueError(f"random seed {random!r} is out of range; {valid}.")
    return int(random)
