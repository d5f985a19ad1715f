"""The README stays true to the code: its settings table and its two commands."""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_readme_settings_table_is_current():
    sys.path.insert(0, os.path.join(ROOT, "tools"))
    import settings_table
    with open(os.path.join(ROOT, "README.md")) as f:
        assert settings_table.markdown().strip() in f.read(), "run tools/settings_table.py and paste its table"


def test_ci_runs_the_readme_test_command_verbatim():
    with open(os.path.join(ROOT, "README.md")) as f:
        readme = f.read()
    with open(os.path.join(ROOT, ".ci", "run")) as f:
        ci = f.read()
    cmd = [ln for ln in ci.splitlines() if "pytest" in ln]
    assert len(cmd) == 1 and cmd[0].strip() in readme
