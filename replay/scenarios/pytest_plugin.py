"""The pytest plugin (entry point `pytest11`): `*.scenario.toml` files are test files.

Each scenario file is run once (in-process, deterministic) and each of its expectations is a
test item, named by the expectation's `name` (or its check kind and position). A failed check
reads like an assertion: which check, which drone, at what time, the value against the
threshold. A file that cannot be loaded is one failing item, `load`, with the file, field and
reason. `--scenario-record DIR` keeps each generated run's MCAP log under DIR/<name>/.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from replay.scenarios.loading import SUFFIX

if TYPE_CHECKING:  # the runner (core, recorder, audit) loads only when a scenario is collected
    from replay.scenarios.expectations import Outcome
    from replay.scenarios.runner import ScenarioResult


class ScenarioCheckError(AssertionError):
    """A failed check, or a scenario that could not be run."""


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("fleetsafe scenarios")
    group.addoption(
        "--scenario-record",
        metavar="DIR",
        default=None,
        help="write each generated scenario's MCAP log under DIR/<name>/",
    )


def pytest_collect_file(parent: pytest.Collector, file_path: Path) -> pytest.Collector | None:
    if file_path.name.endswith(SUFFIX):
        return ScenarioFile.from_parent(parent, path=file_path)
    return None


class ScenarioFile(pytest.File):
    def collect(self) -> Iterator[pytest.Item]:
        from replay.scenarios.loading import ScenarioError, load_resolved

        try:
            res = load_resolved(self.path)
        except ScenarioError as exc:
            yield ScenarioItem.from_parent(self, name="load", index=-1, error=str(exc))
            return
        self._resolved = res
        self._result: ScenarioResult | None = None
        self._error: str | None = None
        seen: dict[str, int] = {}
        for k, e in enumerate(res.scenario.expect):
            name = e.name or e.check
            seen[name] = seen.get(name, 0) + 1
            if seen[name] > 1 or sum((x.name or x.check) == name for x in res.scenario.expect) > 1:
                name = f"{name}[{k}]"
            yield ScenarioItem.from_parent(self, name=name, index=k, error=None)

    def result(self) -> ScenarioResult:
        from replay.scenarios.loading import ScenarioError
        from replay.scenarios.runner import run_resolved

        if self._result is None and self._error is None:
            record = self.config.getoption("--scenario-record")
            out = Path(record) / self._resolved.scenario.name if record else None
            try:
                self._result = run_resolved(self._resolved, out)
            except ScenarioError as exc:
                self._error = str(exc)
        if self._error is not None:
            raise ScenarioCheckError(self._error)
        assert self._result is not None
        return self._result


class ScenarioItem(pytest.Item):
    def __init__(self, *, index: int, error: str | None, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.index = index
        self.error = error
        self.outcome: Outcome | None = None

    def runtest(self) -> None:
        if self.error is not None:
            raise ScenarioCheckError(self.error)
        parent = self.parent
        assert isinstance(parent, ScenarioFile)
        self.outcome = parent.result().outcomes[self.index]
        self.user_properties.append(("value", self.outcome.value))
        self.user_properties.append(("threshold", self.outcome.threshold))
        if not self.outcome.passed:
            raise ScenarioCheckError(self.outcome.message)

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> str:
        if isinstance(excinfo.value, ScenarioCheckError):
            return f"{self.path.name}::{self.name}\n{excinfo.value}"
        return str(super().repr_failure(excinfo))

    def reportinfo(self) -> tuple[Path, int | None, str]:
        return self.path, None, f"scenario {self.parent.name if self.parent else ''}: {self.name}"
