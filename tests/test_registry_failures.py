"""A method missing from the integrator registry makes the engine, CLI and Cycles tests fail.

The registry is the only place a method's integrator is looked up; a build that lost one is broken,
so the tests that render it must fail, never skip. This runs those tests in a child pytest whose
interpreter drops PT, FTV and B from the registry at start-up (a sitecustomize module on
PYTHONPATH), and reads each test's outcome from the child's JUnit XML.
"""
from __future__ import annotations

import os
import subprocess
import sys
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DROPPED = ("PT", "FTV", "B")
TESTS = [
    "tests/test_addon_engine.py::test_f12_equals_native_render",
    "tests/test_addon_engine.py::test_ftv_passes_and_reapply",
    "tests/test_addon_engine.py::test_method_b_fills_its_passes",
    "tests/test_addon_engine.py::test_stop_after_first_pass",
    "tests/test_cli.py::test_cli_renders_exr_equal_to_f12[4.5]",
    "tests/test_cli.py::test_cli_flags_override_the_file",
    "tests/test_cycles_match.py::test_pt_matches_cycles[fig02]",
]
SITECUSTOMIZE = f"""
import sys
sys.path.insert(0, {ROOT!r})
from native.integrators import registry
for name in {DROPPED!r}:
    registry.INTEGRATORS.pop(name)
"""


def test_a_method_missing_from_the_registry_fails_not_skips(tmp_path):
    (tmp_path / "sitecustomize.py").write_text(SITECUSTOMIZE)
    report = tmp_path / "junit.xml"
    env = dict(os.environ, PYTHONPATH=str(tmp_path))
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={report}",
                        *TESTS], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 1, r.stdout[-3000:] + r.stderr[-3000:]     # 1: some tests failed
    outcomes = {}
    for case in ET.parse(report).iter("testcase"):
        kinds = [child.tag for child in case if child.tag in ("failure", "error", "skipped")]
        outcomes[case.get("name")] = kinds[0] if kinds else "passed"
    assert len(outcomes) == len(TESTS), outcomes
    for name, outcome in outcomes.items():
        assert outcome in ("failure", "error"), f"{name}: {outcome} with {DROPPED} missing from the registry"
