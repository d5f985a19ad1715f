"""Print the settings table (native.settings.SPECS) as Markdown, for the README.

    .venv/bin/python tools/settings_table.py

One row per setting: the Render Properties panel it is in, the command-line flag of
`python -m gistyle_addon.render` (the setting's name with dashes; the panel shows the name
title-cased), the default, the range or choices, and the meaning.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from native.settings import SPECS  # noqa: E402


def _fmt(v):
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def markdown() -> str:
    rows = ["| Panel | Flag | Default | Range | Meaning |", "|---|---|---|---|---|"]
    for s in SPECS:
        if s.options():
            rng = ", ".join(f"`{c}`" for c in s.options())
        elif s.min is not None or s.max is not None:
            rng = f"{_fmt(s.min)} – {_fmt(s.max)}"
        else:
            rng = ""
        rows.append(f"| {s.group} | `--{s.name.replace('_', '-')}` | `{_fmt(s.default)}` | {rng} "
                    f"| {s.description.replace('|', '/')} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown())
