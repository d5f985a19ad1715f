"""The README stays true to the code (its settings table, its two commands, its skips) and short
enough to read: the user's manual, with measurements in docs/."""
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


README_MAX_CHARS = 20_000


def test_readme_is_a_manual_not_a_notebook():
    """Under 20,000 characters, and every section a user needs is there."""
    with open(os.path.join(ROOT, "README.md")) as f:
        readme = f.read()
    assert len(readme) < README_MAX_CHARS, (f"README.md has {len(readme)} characters (< {README_MAX_CHARS}): "
                                            "move detail and measurements to docs/")
    headings = {ln[3:].strip() for ln in readme.splitlines() if ln.startswith("## ")}
    for needed in ("The two commands", "Install in Blender", "Walkthrough: a stylised sphere", "Settings",
                   "Scripting", "Headless rendering", "One frame over a cluster",
                   "What the methods compute, and what is approximated", "Limits", "Supported Blender versions",
                   "Tests"):
        assert needed in headings, needed


def test_readme_links_resolve():
    """Every relative link of the README names a file of the repository."""
    with open(os.path.join(ROOT, "README.md")) as f:
        readme = f.read()
    missing = [t for t in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", readme)
               if "://" not in t and not os.path.exists(os.path.join(ROOT, t))]
    assert not missing, missing
