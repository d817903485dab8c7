"""Per-realization random streams.

Each realization's seed ``s`` gives one independent :class:`numpy.random.Generator`
per random component, derived as ``SeedSequence(s, spawn_key=(role,))``. The
role numbers are fixed, so the attack sequence of seed ``s`` is the same whatever
else in the scenario draws random numbers (paired comparisons), and no global
random state is touched.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .errors import ParameterError
from .validation import check_memory

__all__ = ["ROLES", "streams", "normalize_seeds"]

#: Fixed stream numbers of the random components of a scenario.
ROLES = {"attack": 0, "disturbance": 1, "plant": 2, "controller": 3}


def streams(seeds: Sequence[int], role: str, channel: int = 0) -> list[np.random.Generator]:
    """One generator per seed for the component ``role`` (a key of :data:`ROLES`).

    ``channel`` > 0 gives the stream of that output channel of a component drawn per
    channel (``SeedSequence(s, spawn_key=(role, channel))``); channel 0 is the
    component's own stream, the one a single-output scenario uses.
    """
    key = (ROLES[role],) if channel == 0 else (ROLES[role], int(channel))
    return [np.random.default_rng(np.random.SeedSequence(int(s), spawn_key=key)) for s in seeds]


def normalize_seeds(seeds) -> np.ndarray:
    """Return seeds as a 1-D int64 array of distinct non-negative integers.

    An int ``K`` means ``K`` realizations, the seeds ``0 ... K-1`` (as everywhere in
    the toolbox: study files, ``--seeds``); give a sequence (``[7]``) for other seeds.

    Raises
    ------
    ParameterError
        Not a count >= 1 nor a non-empty 1-D sequence of non-negative integers, a
        seed repeated (a repeated seed is the same realization counted twice), or a
        count whose seeds alone would not fit in memory.
    """
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < 1:
            raise ParameterError("seeds", seeds, "a number of realizations K >= 1 (seeds 0 ... K-1), or a "
                                                 "non-empty sequence of seeds")
        check_memory("seeds", int(seeds), 8 * int(seeds), f"the array of {int(seeds)} seeds", "seeds")
        return np.arange(int(seeds), dtype=np.int64)
    arr = np.asarray(seeds) if not isinstance(seeds, (str, bytes, bool)) else np.asarray(object())
    if arr.ndim != 1 or arr.size == 0 or arr.dtype.kind not in "iu" or np.any(arr < 0):
        raise ParameterError("seeds", seeds, "a number of realizations K >= 1 or a non-empty 1-D sequence of "
                                             "non-negative integers")
    unique, counts = np.unique(arr, return_counts=True)
    if np.any(counts > 1):
        raise ParameterError("seeds", arr.tolist(),
                             f"distinct seeds, each one realization; repeated: {unique[counts > 1].tolist()}")
    return arr.astype(np.int64)
