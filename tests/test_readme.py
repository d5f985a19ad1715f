"""The README stays true to the code: its settings table and its two commands."""
import glob
import os
import re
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


SKIP_CALL = re.compile(r"pytest\.(skip|importorskip|xfail)\(|mark\.(skipif|xfail)\b")


def test_every_skip_is_a_machine_condition_listed_in_the_readme():
    """A skip in tests/ carries its reason as a string literal on the same line, and that reason
    appears in the README's test section (the list of what a machine can lack)."""
    with open(os.path.join(ROOT, "README.md")) as f:
        tests_section = f.read().split("\n## Tests\n", 1)[1]
    unlisted = []
    for path in sorted(glob.glob(os.path.join(ROOT, "tests", "**", "*.py"), recursive=True)):
        if os.path.samefile(path, __file__):
            continue
        with open(path) as f:
            for n, line in enumerate(f, 1):
                if not SKIP_CALL.search(line):
                    continue
                reason = re.search(r"""(["'])(.+?)\1""", line)
                if reason is None or reason.group(2) not in tests_section:
                    unlisted.append(f"{os.path.relpath(path, ROOT)}:{n}: {line.strip()}")
    assert not unlisted, "skips not listed in the README's test section:\n" + "\n".join(unlisted)
