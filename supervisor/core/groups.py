"""Several instants' rows and persons stacked for one vectorized `decide` (see instants.py).

Row r belongs to instant `row_group[r]` and decides at `now_ns[r]`; it sees only the persons
and sources of its own instant. The per-row flags say what a one-instant call would have
concluded about its whole snapshot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

I64 = npt.NDArray[np.int64]
Bool = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class Groups:
    now_ns: I64  # (N,) each row's decision time
    row_group: I64  # (N,)
    person_group: I64  # (M,)
    source_group: I64  # (S,)
    persons_ok: Bool  # (N,) every person of the row's instant finite
    no_sources: Bool  # (N,) the row's instant has no required source
    has_persons: Bool  # (N,) the row's instant has at least one person
