#!/usr/bin/env python3
"""The sentences of README.md and docs/*.md that state an ordering or a size of a result, checked
against the table each reads from.

The claims are in docs/claims.toml. Each names a file, words that must be in it (the sentence, so a
claim cannot outlive its text), the table it reads (the `<!-- from: COMMAND -->` marker's command,
with ` (table N)` for a command's N-th table, or `study` for the README's results table; in
`table_file` if not the claim's own file), and a check: a Python expression over that table. CI checks the tables against their commands first
(.ci/readme-tables.py), so a claim that passes here holds for what the commands print.

In a check:
- `row("name")` is the table's row whose first cell contains `name`; `row("name")["robot s"]` the
  cell under the column whose header starts with `robot s`, read as numbers: a cell
  `45.1 ± 0.1 / 48.6 ± 0.9 / 51.7 ± 1.1` is a list of three (mean, half-width) pairs `H`, `P`, `C`
  (`v.H`, `v.P`, `v.C`, each with `.mean`, `.lo`, `.hi`), and a cell `4 (2 tied), 7 of 10` the
  list of every number in it (`v.n`).
- `apart(a, b)`: the intervals of a and b do not overlap; `below(a, b)`: a's interval lies wholly
  below b's.
- The study table: `study("robot_time_s").H` and so on, with the same fields.

Usage: .ci/claims.py [--claims FILE]   (exits 1, naming each claim that fails)
"""
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MARKER = re.compile(r"^<!-- from: (.+?)(?: \(table (\d+)\))? -->$")
NUMBER = re.compile(r"[-+−]?\d+(?:\.\d+)?")


class Value:
    """One algorithm's figure: a mean and the half-width of its interval (0 if none)."""

    def __init__(self, mean, half=0.0):
        self.mean, self.half = mean, half
        self.lo, self.hi = mean - half, mean + half

    def __repr__(self):
        return f"{self.mean} ± {self.half}"


class Cell(list):
    """A cell's numbers; H / P / C cells also as `.H`, `.P`, `.C`."""

    def __init__(self, text):
        super().__init__()
        self.text = text
        self.n = [float(x.replace("−", "-")) for x in NUMBER.findall(text)]
        parts = [p.strip() for p in text.split(" / ")]
        if len(parts) == 3:
            for p in parts:
                nums = [float(x.replace("−", "-")) for x in NUMBER.findall(p)]
                if nums:
                    self.append(Value(nums[0], nums[1] if len(nums) > 1 and "±" in p else 0.0))
        if len(self) == 3:
            self.H, self.P, self.C = self
        elif len(self.n) >= 2 and "±" in text:
            self.append(Value(self.n[0], self.n[1]))
            self.mean, self.half = self.n[0], self.n[1]
            self.lo, self.hi = self.mean - self.half, self.mean + self.half

    def __repr__(self):
        return self.text


def apart(a, b):
    return a.hi < b.lo or b.hi < a.lo


def below(a, b):
    return a.hi < b.lo


def marked_table(lines, command, n):
    """The n-th `|` table after the marker of `command` (the first marker whose command and table
    number match)."""
    for i, line in enumerate(lines):
        m = MARKER.match(line.strip())
        if m and m.group(1) == command and int(m.group(2) or 1) == n:
            j = i + 1
            while j < len(lines) and not lines[j].startswith("|"):
                j += 1
            rows = []
            while j < len(lines) and lines[j].startswith("|"):
                rows.append([c.strip() for c in lines[j].strip().strip("|").split("|")])
                j += 1
            return rows
    return None


def study_table(lines):
    """The README's results table: metric → its three algorithms' cells (mean ± half-width (SD))."""
    rows = {}
    inside = False
    for line in lines:
        if re.match(r"^metric +hindsight +predict_then_act", line):
            inside = True
            continue
        if inside:
            if not line.strip() or line.startswith("```"):
                break
            name, rest = line.split(None, 1)
            ours = rest.split("│")[0]
            cells = re.findall(r"[-\d.]+ ± [-\d.]+|[-\d.]+ \([-\d.]+\)", ours)
            values = []
            for c in cells:
                nums = [float(x) for x in NUMBER.findall(c)]
                values.append(Value(nums[0], nums[1] if "±" in c else 0.0))
            cell = Cell("")
            cell.extend(values)
            cell.H, cell.P, cell.C = values
            rows[name] = cell
    return rows


def plain(text):
    """Text without markdown's emphasis and code marks, its whitespace one space."""
    return " ".join(text.replace("*", "").replace("`", "").split())


def check(claim):
    """None if the claim holds, else why not."""
    path = ROOT / claim["file"]
    text = path.read_text()
    if plain(claim["says"]) not in plain(text):
        return f"{claim['file']} no longer says {claim['says']!r}"
    lines = (ROOT / claim.get("table_file", claim["file"])).read_text().splitlines()
    names = {"apart": apart, "below": below}
    for f in (abs, all, any, len, max, min, range, round, sum):
        names[f.__name__] = f
    source = claim["table"]
    if source == "study":
        table = study_table(lines)
        if not table:
            return f"{claim.get('table_file', claim['file'])} has no results table"
        names["study"] = lambda metric: table[metric]
    else:
        m = re.match(r"^(.+?)(?: \(table (\d+)\))?$", source)
        rows = marked_table(lines, m.group(1), int(m.group(2) or 1))
        if rows is None:
            return f"{claim.get('table_file', claim['file'])} has no table marked `{source}`"
        header = rows[0]

        def row(name):
            found = [r for r in rows[2:] if name in r[0]]
            if len(found) != 1:
                raise KeyError(f"{len(found)} rows match {name!r}")
            cells = {}
            for h, c in zip(header, found[0]):
                cells[h] = Cell(c)

            class Row(dict):
                def __getitem__(self, key):
                    hits = [v for k, v in self.items() if k.startswith(key)]
                    if len(hits) != 1:
                        raise KeyError(f"{len(hits)} columns start with {key!r}")
                    return hits[0]

            return Row(cells)

        names["row"] = row
    try:
        ok = eval(claim["check"], {"__builtins__": {}, **names})
    except Exception as e:  # noqa: BLE001: the claim's own error, said with its claim
        return f"`{claim['check']}` cannot be read: {e!r}"
    return None if ok else f"`{claim['check']}` is false"


def main():
    args = sys.argv[1:]
    claims_file = ROOT / "docs/claims.toml"
    if args[:1] == ["--claims"]:
        claims_file = Path(args[1])
    claims = tomllib.loads(claims_file.read_text())["claim"]
    failed = 0
    for c in claims:
        why = check(c)
        if why:
            failed += 1
            print(f"claim {c['says']!r} ({c['file']}): {why}", file=sys.stderr)
        else:
            print(f"claim {c['says']!r}: holds")
    print(f"{len(claims) - failed} of {len(claims)} claims hold")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
