"""JUnit XML of scenario results: one testsuite per scenario file, one testcase per check.

The layout CI systems read (Jenkins, GitLab, GitHub test reporters): `testsuites` >
`testsuite name= tests= failures= errors= time=` > `testcase classname= name= time=`, a failed
check carrying `<failure message=...>` and a scenario that could not run `<error>`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from replay.scenarios.runner import ScenarioResult


def junit_xml(results: list[ScenarioResult], errors: dict[str, str]) -> bytes:
    root = ET.Element("testsuites", name="fleetsafe test")
    total = failures = n_errors = 0
    for r in results:
        suite = ET.SubElement(root, "testsuite", name=r.name, file=r.origin)
        fails = sum(not o.passed for o in r.outcomes)
        suite.set("tests", str(len(r.outcomes)))
        suite.set("failures", str(fails))
        suite.set("errors", "0")
        suite.set("time", f"{r.wall_s:.3f}")
        for o in r.outcomes:
            case = ET.SubElement(suite, "testcase", classname=r.name, name=o.name)
            case.set("time", f"{r.wall_s / max(1, len(r.outcomes)):.3f}")
            if not o.passed:
                f = ET.SubElement(case, "failure", message=o.message, type=o.check)
                f.text = o.message
            else:
                out = ET.SubElement(case, "system-out")
                out.text = o.message
        total += len(r.outcomes)
        failures += fails
    for origin, why in errors.items():
        suite = ET.SubElement(root, "testsuite", name=Path(origin).name, file=origin)
        suite.set("tests", "1")
        suite.set("failures", "0")
        suite.set("errors", "1")
        suite.set("time", "0.000")
        case = ET.SubElement(suite, "testcase", classname=Path(origin).name, name="load")
        case.set("time", "0.000")
        err = ET.SubElement(case, "error", message=why, type="ScenarioError")
        err.text = why
        total += 1
        n_errors += 1
    root.set("tests", str(total))
    root.set("failures", str(failures))
    root.set("errors", str(n_errors))
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)
