"""The results registry: every published table equals its committed JSON file, and every figure of the
README's results tables is one of those files' figures."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("results_tables", ROOT / "benchmarks" / "results_tables.py")
results_tables = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(results_tables)

NUMBER = r"(?<![\w.-])\d+(?:\.\d+)?(?:e[+-]?\d+)?"  # not a name's digits (Florence-2, MT10)


def _figures(text: str) -> set[str]:
    """Every number of a text as written; links and section signs left out."""
    text = re.sub(r"\]\([^)]*\)", "]", text).replace("\u2212", "-").replace("\u2009", " ")
    text = re.sub(r"§\s?\d+(?:\.\d+)*", "", text)
    return set(re.findall(NUMBER, text))


def _half_unit(written: str) -> float:
    """Half the last written digit's unit: the rounding a figure as written allows (65 for 65.1, 3.87e-5)."""
    mantissa, _, exponent = written.partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 0.5 * 10.0 ** (int(exponent or 0) - decimals)


def _unexplained(written: set[str], known: set[str]) -> list[str]:
    """The figures of ``written`` that are no figure of ``known``, rounded as written."""
    values = sorted(float(k) for k in known)
    return sorted(w for w in written if not any(abs(float(w) - v) <= _half_unit(w) * (1 + 1e-9) for v in values))


def _registry_figures(page: str) -> set[float]:
    """The figures of every registry file of one page: its cells and its named figures."""
    out = set()
    for path in (results_tables.DATA / "tables").rglob("*.json"):
        entry = json.loads(path.read_text())
        if entry["page"] != page:
            continue
        header, rows = results_tables.table_rows(entry)
        out |= _figures(json.dumps([header, rows, entry.get("figures", {})], ensure_ascii=False))
    return out


def _readme_rows() -> list[tuple[str, str, list[str]]]:
    """(what, figures cell, linked pages) of the README's two results tables ('ours' and 'result')."""
    text = (ROOT / "README.md").read_text()
    rows = []
    for section, column in (("## What reproduces the paper", 2), ("## Results at a glance", 1)):
        for line in text.split(section, 1)[1].split("\n## ", 1)[0].splitlines():
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not line.startswith("|") or line.startswith("|---") or cells[0] in ("what", "the paper's claim"):
                continue
            links = [t.partition("#")[0] for t in re.findall(r"\]\(([^)\s#]+)", cells[column])] or [
                t.partition("#")[0] for t in re.findall(r"\]\(([^)\s#]+)", line)
            ]
            rows.append((cells[0], cells[column], links))
    return rows


ROWS = _readme_rows()


def test_every_published_table_equals_its_registry_file():
    assert results_tables.check() == []


def test_the_readme_is_checked():
    assert len(ROWS) >= 15 and all(links for what, cell, links in ROWS if "not tested" not in cell), ROWS


@pytest.mark.parametrize(("what", "cell", "links"), ROWS, ids=[what[:40] for what, _, _ in ROWS])
def test_readme_figures_come_from_the_registry(what, cell, links):
    """Every figure of a README results row is a figure of the registry files of the pages it links
    (the row's own protocol, its first cell, aside)."""
    known = set().union(*(_registry_figures(page) for page in links)) if links else set()
    missing = _unexplained(_figures(cell) - _figures(what), known)
    assert not missing, f"README row {what!r}: {missing} in no registry file of {links}"


def _tiny_site(tmp_path, monkeypatch, cell="0.5"):
    page = tmp_path / "docs" / "results" / "x.md"
    page.parent.mkdir(parents=True)
    data = tmp_path / "docs" / "results" / "data"
    (data / "tables" / "x").mkdir(parents=True)
    entry = {"page": "docs/results/x.md", "command": "beast toy", "published_in": "abc1234", "date": "2026-12-24",
             "machine": "m", "provenance": "transcribed", "header": ["arm", "success"],
             "rows": [["a", cell]]}  # fmt: skip
    (data / "tables" / "x" / "t.json").write_text(json.dumps(entry))
    page.write_text("# X\n\n<!-- results: tables/x/t.json -->\n\n| arm | success |\n|---|---|\n| a | 0.5 |\n")
    monkeypatch.setattr(results_tables, "ROOT", tmp_path)
    monkeypatch.setattr(results_tables, "DATA", data)
    return page


def test_the_check_finds_a_changed_figure_a_table_without_a_file_and_a_stray_file(tmp_path, monkeypatch):
    page = _tiny_site(tmp_path, monkeypatch)
    assert results_tables.check([page]) == []
    page.write_text(page.read_text().replace("| a | 0.5 |", "| a | 0.6 |"))
    assert "the table differs from tables/x/t.json" in results_tables.check([page])[0]
    assert results_tables.write([page]) == 1 and "| a | 0.5 |" in page.read_text()
    page.write_text(page.read_text() + "\n| b | c |\n|---|---|\n| 1 | 2 |\n")
    assert any("without a `<!-- results: FILE -->` marker" in p for p in results_tables.check([page]))
    page.write_text(page.read_text().replace("<!-- results: tables/x/t.json -->", "<!-- not a result -->"))
    assert any("t.json: no page shows it" in p for p in results_tables.check([page]))


def test_adopt_gives_a_page_its_files_and_markers(tmp_path, monkeypatch):
    page = _tiny_site(tmp_path, monkeypatch)
    page.write_text(page.read_text() + "\n## More runs\n\n`beast eval --task t`:\n\n| k | v |\n|---|---|\n| n | 3 |\n")
    (made,) = results_tables.adopt(page)
    entry = json.loads(made.read_text())
    assert made.name == "more-runs.json" and entry["rows"] == [["n", "3"]] and entry["command"] == "beast eval --task t"
    assert "<!-- results: tables/x/more-runs.json -->" in page.read_text()
    assert results_tables.check([page]) == []


def _answer(page: Path) -> str | None:
    """A results page's answer: its ``## The answer`` section, or its opening ``**The answer.**`` paragraph."""
    match = re.search(r"## The answer[^\n]*\n.*?(?=\n## |\Z)|\*\*The answer\.\*\*.*?\n\n", page.read_text(), re.S)
    return match.group(0) if match else None


ANSWERED = [p for p in sorted((ROOT / "docs" / "results").glob("*.md")) if _answer(p)]


def test_the_results_pages_open_with_an_answer():
    assert {p.stem for p in ANSWERED} >= {"aloha", "libero", "realtime", "teleop", "toy"}


@pytest.mark.parametrize("page", ANSWERED, ids=[p.stem for p in ANSWERED])
def test_answer_figures_come_from_the_registry(page):
    """Every figure of a page's answer is a figure of the registry files of that page or the pages it links."""
    text = _answer(page)
    links = {str(page.relative_to(ROOT))}
    for target in re.findall(r"\]\(([^)\s#]+\.md)", text):
        links.add(str((page.parent / target).resolve().relative_to(ROOT)))
    known = set().union(*(_registry_figures(p) for p in links))
    missing = _unexplained(_figures(text), known)
    assert not missing, f"{page.name}'s answer: {missing} in no registry file of {sorted(links)}"
