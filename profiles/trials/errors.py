"""Errors of the bench toolchain. Every message names the file or trial it is about."""

from __future__ import annotations


class TrialsError(Exception):
    """Base class: a campaign cannot be processed as asked."""


class ManifestError(TrialsError):
    """The campaign manifest is malformed: the message names the file, the field and the range."""


class TrialError(TrialsError):
    """One trial cannot be processed; `trial_id` names it and the message starts with it."""

    def __init__(self, trial_id: str, message: str) -> None:
        self.trial_id = trial_id
        self.reason = message
        super().__init__(f"trial {trial_id!r}: {message}")


class FitError(TrialsError):
    """A fit or its prediction bound cannot be made from the data (too few trials, say)."""
