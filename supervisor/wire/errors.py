"""The one error a codec raises: which field was wrong, and how."""

from __future__ import annotations


class WireError(ValueError):
    """A payload refused on arrival. `field` is a dotted path (`persons[2].position_m`)."""

    def __init__(self, field: str, problem: str) -> None:
        super().__init__(f"{field}: {problem}")
        self.field = field
        self.problem = problem
