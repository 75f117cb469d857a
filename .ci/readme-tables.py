#!/usr/bin/env python3
"""Every table of README.md and docs/*.md marked `<!-- from: COMMAND -->` is what COMMAND prints now.

For each marker, in README.md and then in every docs/*.md (sorted), runs COMMAND from the
repository's root and compares the markdown table (the run of lines starting with `|`) that follows
the marker with the first such table in the command's output; `<!-- from: COMMAND (table N) -->`
takes its N-th table instead. A command that marks several tables runs once. With --write, puts the
fresh tables into each file instead. Exits 1 on a difference.
"""
import re
import subprocess
import sys
import time
from pathlib import Path

MARKER = re.compile(r"^<!-- from: (.+?)(?: \(table (\d+)\))? -->$")
OUTPUTS = {}


def output(root, command):
    """What `command` prints, run once however many tables it marks."""
    if command not in OUTPUTS:
        began = time.monotonic()
        OUTPUTS[command] = subprocess.run(
            command, shell=True, cwd=root, check=True, capture_output=True, text=True
        ).stdout.splitlines()
        print(f"`{command}` ran in {time.monotonic() - began:.0f} s")
    return OUTPUTS[command]


def nth_table(lines, n):
    """The `n`-th (from 1) run of `|` lines."""
    at = 0
    for _ in range(n):
        at, rows = table(lines, at)
        at += len(rows)
    return rows


def table(lines, start=0):
    """The first run of `|` lines at or after `start`: (first index, lines)."""
    i = start
    while i < len(lines) and not lines[i].startswith("|"):
        i += 1
    j = i
    while j < len(lines) and lines[j].startswith("|"):
        j += 1
    return i, lines[i:j]


def check(root, path, write):
    """Checks (or with `write`, rewrites) one file's marked tables: (markers, differences)."""
    name = path.relative_to(root).as_posix()
    lines = path.read_text().splitlines()
    failed = 0
    out = list(lines)
    # Walk backwards so replacements do not shift the markers still to come.
    markers = [
        (i, m.group(1), int(m.group(2) or 1))
        for i, l in enumerate(lines)
        if (m := MARKER.match(l.strip()))
    ]
    for i, command, n in reversed(markers):
        fresh = nth_table(output(root, command), n)
        at, old = table(lines, i + 1)
        if not fresh:
            print(f"{name} line {i + 1}: `{command}` printed no table", file=sys.stderr)
            failed += 1
        elif fresh != old:
            failed += not write
            print(f"{name} line {i + 1}: the table differs from what `{command}` prints", file=sys.stderr)
            out[at : at + len(old)] = fresh
        else:
            print(f"{name} line {i + 1}: `{command}`: same table")
    if write and out != lines:
        path.write_text("\n".join(out) + "\n")
    return len(markers), failed


def main():
    root = Path(__file__).resolve().parent.parent
    write = "--write" in sys.argv[1:]
    files = [root / "README.md"] + sorted((root / "docs").glob("*.md"))
    markers = failed = 0
    for path in files:
        m, f = check(root, path, write)
        markers += m
        failed += f
    if not markers:
        sys.exit("neither README.md nor docs/*.md has a `<!-- from: COMMAND -->` marker")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
