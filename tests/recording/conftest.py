"""The recorder tests share the replay tests' small recorded log."""

from tests.replay.conftest import small_log

__all__ = ["small_log"]
