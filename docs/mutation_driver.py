"""Run mutmut's mutants in one pytest session (docs/mutation.md, "the stop envelope, the audit
and the remaining core modules").

mutmut forks a fresh pytest per mutant, so session fixtures (recorded logs) are built again for
every mutant; on a loaded 2-core machine that made the audit's mutants cost a minute each. This
driver uses mutmut's own mutated tree and trampolines, with the same rule for which tests run,
and builds fixtures once.

    mutmut run "some.module.*"           # once: makes mutants/ and mutants/mutmut-stats.json
    cp -r mutants /tmp/mcopy && cd /tmp/mcopy   # a copy: mutmut's own runs use mutants/
    nice -n 19 python /path/to/docs/mutation_driver.py NAMES OUT.json [--covering] [TESTS ...]

NAMES: a file of mutant names, one a line (as `mutmut results` prints them). With
`--covering`, each mutant runs the tests that mutmut's stats say reach its function, plus TESTS;
without it, TESTS only (e.g. a new test file against the survivors). It stops at a mutant's first
failing test, as mutmut does, after a baseline pass with no mutant active, which must pass.
"""

from __future__ import annotations

import json
import os
import sys
from typing import Any

import pytest
from _pytest.runner import runtestprotocol
from mutmut.mutation.trampoline import set_mutant_under_test

sys.path.insert(0, os.getcwd())  # the mutated tree, not the installed one


def main(argv: list[str]) -> int:
    names_file, out_file, *rest = argv
    covering = "--covering" in rest
    extra = [a for a in rest if a != "--covering"]
    with open(names_file) as f:
        names = [ln.split()[0].rstrip(":") for ln in f if ln.strip()]
    with open("mutmut-stats.json") as f:
        stats = json.load(f)["tests_by_mangled_function_name"]
    cover = {
        n: set(stats.get(n.rsplit("__mutmut_", 1)[0], [])) if covering else set() for n in names
    }
    files = sorted({t.split("::")[0] for c in cover.values() for t in c} | set(extra))
    results: dict[str, Any] = {}

    class Loop:
        @pytest.hookimpl(tryfirst=True)
        def pytest_runtestloop(self, session: pytest.Session) -> bool:
            import supervisor

            assert supervisor.__file__.startswith(os.getcwd()), "run it in the mutants/ copy"
            chosen = {i.nodeid for i in session.items if i.nodeid.split("::")[0] in extra}
            plan = [(n, [i for i in session.items if i.nodeid in cover[n] | chosen]) for n in names]
            union = [i for i in session.items if any(i in items for _n, items in plan)]
            set_mutant_under_test("")
            for k, item in enumerate(union):
                nxt = union[k + 1] if k + 1 < len(union) else None
                if any(r.failed for r in runtestprotocol(item, nextitem=nxt, log=False)):
                    raise SystemExit(f"the baseline fails: {item.nodeid}")
            firsts = [items[0] if items else None for _n, items in plan]
            for k, (name, items) in enumerate(plan):
                set_mutant_under_test(name)
                after = next((f for f in firsts[k + 1 :] if f is not None), None)
                killed_by = None
                for j, item in enumerate(items):
                    nxt = items[j + 1] if j + 1 < len(items) else after
                    if any(r.failed for r in runtestprotocol(item, nextitem=nxt, log=False)):
                        killed_by = item.nodeid
                        session._setupstate.teardown_exact(after)
                        break
                status = "killed" if killed_by else "survived" if items else "no tests"
                results[name] = {"status": status, "tests": len(items), "killed_by": killed_by}
                print(name, status, killed_by or "", flush=True, file=sys.__stderr__)
            set_mutant_under_test("")
            with open(out_file, "w") as f:
                json.dump(results, f, indent=1)
            return True

    # warnings do not kill a mutant here (mutmut's runs treat them as errors): never a false kill
    args = ["-q", "-p", "no:cacheprovider", "-p", "no:xdist", "-W", "ignore", "--assert=plain"]
    args += ["--tb=no"]
    return int(pytest.main([*args, *files], plugins=[Loop()]))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
