"""The results registry: every published table is a committed JSON file, and the pages are made from them.

    .venv/bin/python benchmarks/results_tables.py            # check: every table equals its file (exit 1 if not)
    .venv/bin/python benchmarks/results_tables.py --write    # rewrite the tables of the pages from their files
    .venv/bin/python benchmarks/results_tables.py --adopt docs/results/NEW.md   # give a page's new tables files

A table of a covered page (``PAGES``) is preceded by a marker line, ``<!-- results: tables/PAGE/NAME.json -->``,
naming its file under ``docs/results/data/``. The file holds what a reader needs to check the figures::

    {"page": "docs/results/toy.md", "section": "...", "command": "beast toy --seed 0 --out outputs/toy",
     "published_in": "3f2a9c1", "date": "2026-12-23", "machine": "...", "provenance": "...",
     "header": [...], "rows": [[...], ...]}

``rows`` are the table's cells as published (the per-seed values where the page gives them), or, for a
file with ``"generated_by": "study"``, computed from the study's own results file (``"source"``), so
those tables follow the runs. ``provenance`` says whether the cells were written by the run
(``"generated"``) or transcribed from the run's output when it was published (``"transcribed"``: the
run's raw files were not committed then; the command and the commit re-measure it). Tables that are
not results (a key's meaning, a file layout) are marked ``<!-- not a result -->`` instead.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "results" / "data"
MEASURED_GUIDES = ("tokenizer", "baselines", "metaworld", "lerobot", "simulation", "data")
PAGES = [*sorted((ROOT / "docs" / "results").glob("*.md")), *(ROOT / "docs" / f"{p}.md" for p in MEASURED_GUIDES)]
MARKER = re.compile(r"^<!-- results: (\S+\.json) -->$")
NOT_A_RESULT = "<!-- not a result -->"
MACHINE = "the project's development machine: 2 x86 CPU cores (AVX-512, avx512_bf16), 24 GiB, no GPU"


def split_row(line: str) -> list[str]:
    """The cells of one Markdown table line (``| a | b |``)."""
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def render(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table: the header, the ``|---|`` line and one line per row."""
    lines = ["| " + " | ".join(cells) + " |" for cells in [header, *rows]]
    return [lines[0], "|" + "---|" * len(header), *lines[1:]]


def _study_table(entry: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """``beast study``'s table of its results file (``source``)."""
    from beast.experiments.study import summary_table

    return summary_table(json.loads((DATA / entry["source"]).read_text())["runs"])


POLICY_NAMES = {"act": "ACT", "beast-act": "BEAST-ACT", "beast-d": "BEAST-D", "flow": "Flow"}


def _train_speed_table(entry: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """``train_speed_vs_old.py``'s files (``sources``: ``{"file", "data"}``): per policy, steps/s of the old
    commit, of this code's variants, and the last variant's ratio to the old code."""
    header, rows = [], []
    for source in entry["sources"]:
        result = json.loads((DATA / source["file"]).read_text())
        variants = list(result["variants"])
        old = result["old"]
        header = ["policy (data)", old, *(f"this code, {v}" for v in variants), f"ratio to {old}"]
        by_name = {r["candidate"]: r for r in result["rows"]}
        for policy in dict.fromkeys(r["candidate"].split()[0] for r in result["rows"]):
            cells = [by_name[f"{policy} old ({old})"], *(by_name[f"{policy} {v}"] for v in variants)]
            speeds = [f"{c['steps_per_s']:.2f}" for c in cells]
            ratio = f"**{cells[-1]['ratio_to_old']:.2f}x**"
            rows.append([f"{POLICY_NAMES.get(policy, policy)} ({source['data']})", *speeds, ratio])
    return header, rows


GENERATORS = {"study": _study_table, "train_speed": _train_speed_table}


def table_rows(entry: dict[str, Any]) -> tuple[list[str], list[list[str]]]:
    """The header and rows of a registry entry (computed for a generated one)."""
    if "generated_by" in entry:
        return GENERATORS[entry["generated_by"]](entry)
    return entry["header"], entry["rows"]


def tables(lines: list[str]) -> list[tuple[int, int]]:
    """``(first, end)`` line ranges of the Markdown tables of a page (header through last row)."""
    out, i = [], 0
    while i < len(lines) - 1:
        if lines[i].startswith("|") and re.fullmatch(r"\|(-+\|)+", lines[i + 1].strip()):
            end = i + 2
            while end < len(lines) and lines[end].startswith("|"):
                end += 1
            out.append((i, end))
            i = end
        else:
            i += 1
    return out


def _heading_before(lines: list[str], index: int) -> str:
    for line in reversed(lines[:index]):
        if line.startswith("#"):
            return line.lstrip("#").strip()
    return ""


def _marker_of(lines: list[str], first: int) -> str | None:
    """The marker line just above a table (blank lines and nothing else between)."""
    j = first - 1
    while j >= 0 and not lines[j].strip():
        j -= 1
    return lines[j].strip() if j >= 0 and lines[j].startswith("<!--") else None


def check(pages: list[Path] = PAGES) -> list[str]:
    """Every problem of the registry: a table without a file, a file that differs from its table, a stray file."""
    problems, used = [], set()
    for page in pages:
        lines = page.read_text().splitlines()
        name = page.relative_to(ROOT)
        for first, end in tables(lines):
            marker = _marker_of(lines, first)
            if marker == NOT_A_RESULT:
                continue
            match = MARKER.match(marker or "")
            if match is None:
                problems.append(f"{name}:{first + 1}: a table without a `<!-- results: FILE -->` marker")
                continue
            path = DATA / match.group(1)
            used.add(path.resolve())
            if not path.is_file():
                problems.append(f"{name}:{first + 1}: {match.group(1)} does not exist")
                continue
            entry = json.loads(path.read_text())
            for key in ("page", "command", "published_in", "date", "machine", "provenance"):
                if key not in entry:
                    problems.append(f"{match.group(1)}: no `{key}`")
            if entry.get("page") != str(name):
                problems.append(f"{match.group(1)}: `page` is {entry.get('page')!r}, the table is in {name}")
            if lines[first:end] != render(*table_rows(entry)):
                problems.append(f"{name}:{first + 1}: the table differs from {match.group(1)} (run --write)")
    for path in sorted((DATA / "tables").rglob("*.json")):
        if path.resolve() not in used:
            problems.append(f"{path.relative_to(DATA)}: no page shows it")
    return problems


def write(pages: list[Path] = PAGES) -> int:
    """Rewrite every marked table from its file; returns how many changed."""
    changed = 0
    for page in pages:
        lines = page.read_text().splitlines()
        for first, end in reversed(tables(lines)):
            match = MARKER.match(_marker_of(lines, first) or "")
            if match and (DATA / match.group(1)).is_file():
                new = render(*table_rows(json.loads((DATA / match.group(1)).read_text())))
                if lines[first:end] != new:
                    lines[first:end], changed = new, changed + 1
        page.write_text("\n".join(lines) + "\n")
    return changed


def _slug(text: str) -> str:
    """A file name from a heading: its first words, at most 40 characters."""
    words, name = re.sub(r"[^a-z0-9]+", " ", text.lower()).split(), ""
    for word in words:
        if len(name) + len(word) + 1 > 40 and name:
            break
        name = f"{name}-{word}" if name else word
    return name or "table"


def _bash_blocks(lines: list[str], start: int, stop: int) -> list[tuple[int, str]]:
    """``(line, text)`` of the ``bash`` blocks between two lines."""
    out, inside, block, at = [], False, [], 0
    for i in range(start, stop):
        line = lines[i]
        if line.startswith("```"):
            if inside and block:
                out.append((at, "\n".join(block)))
            inside, block, at = line.strip() in ("```bash", "```sh"), [], i
        elif inside:
            block.append(line)
    return out


_COMMAND = re.compile(r"`((?:[A-Z_]+=\S+ )*(?:\.venv\S*/bin/python |bash |beast |make )[^`]+)`")


def _command_for(lines: list[str], first: int) -> str | None:
    """The command that printed a table: one written in the paragraph just above it, else the last
    ``bash`` block of its section above it, else the first below it in the section, else the last one
    above it in the page (``None`` when there is none)."""
    start = first
    while start > 0 and first - start < 15 and not lines[start - 1].startswith(("#", "|", "```")):
        start -= 1
    inline = _COMMAND.findall(" ".join(lines[start:first]))
    if inline:
        return inline[-1]
    heads = [i for i, line in enumerate(lines) if line.startswith("#")]
    top = max((i for i in heads if i < first), default=0)
    stop = min((i for i in heads if i > first), default=len(lines))
    section = _bash_blocks(lines, top, stop)
    above = [text for at, text in section if at < first]
    below = [text for at, text in section if at > first]
    earlier = [text for _, text in _bash_blocks(lines, 0, top)]
    return above[-1] if above else below[0] if below else earlier[-1] if earlier else None


def _published(page: Path, row_line: str) -> tuple[str, str]:
    """The commit (and its date) that last brought this exact row into the page."""
    out = subprocess.run(["git", "log", "-S", row_line, "--format=%h %cs", "--", str(page.relative_to(ROOT))],
                         cwd=ROOT, capture_output=True, text=True, check=False).stdout.split()  # fmt: skip
    return (out[0], out[1]) if len(out) >= 2 else ("uncommitted", "")


def adopt(page: Path) -> list[Path]:
    """Give every unmarked table of ``page`` a registry file (transcribed) and a marker; returns the files."""
    lines = page.read_text().splitlines()
    made, stem, names, markers = [], page.stem, set(), []
    for first, end in tables(lines):
        if _marker_of(lines, first) is not None:
            continue
        section = _heading_before(lines, first)
        base = name = _slug(section)
        k = 2
        while (DATA / "tables" / stem / f"{name}.json").exists() or name in names:
            name, k = f"{base}-{k}", k + 1
        names.add(name)
        header, rows = split_row(lines[first]), [split_row(r) for r in lines[first + 2 : end]]
        commit, date = _published(page, lines[end - 1])
        entry = {"page": str(page.relative_to(ROOT)), "section": section, "command": _command_for(lines, first),
                 "published_in": commit, "date": date, "machine": MACHINE, "provenance": "transcribed",
                 "header": header, "rows": rows}  # fmt: skip
        path = DATA / "tables" / stem / f"{name}.json"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(entry, indent=1, ensure_ascii=False) + "\n")
        markers.append((first, f"<!-- results: {path.relative_to(DATA)} -->"))
        made.append(path)
    for first, marker in reversed(markers):
        lines[first:first] = [marker, ""]
    page.write_text("\n".join(lines) + "\n")
    return made


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--write", action="store_true", help="rewrite the pages' tables from their files")
    parser.add_argument("--adopt", type=Path, nargs="*", help="give these pages' unmarked tables files")
    args = parser.parse_args(argv)
    if args.adopt is not None:
        for page in args.adopt:
            for path in adopt(page.resolve()):
                print(f"wrote {path.relative_to(ROOT)}")
        return 0
    if args.write:
        print(f"{write()} tables rewritten")
    problems = check()
    for problem in problems:
        print(problem)
    print(f"{len(problems)} problems" if problems else "every table equals its file")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
