"""Every Python example of the README and of docs/ runs; every local link points at a file that exists."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), ROOT / "benchmarks" / "README.md"]
BLOCKS = [
    (page, i, code)
    for page in PAGES
    for i, code in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S))
]


@pytest.mark.parametrize(("page", "index", "code"), BLOCKS, ids=[f"{p.relative_to(ROOT)}:{i}" for p, i, _ in BLOCKS])
def test_example_runs(page, index, code, tmp_path, monkeypatch):
    from beast.tokenizer_registry import TOKENIZERS

    monkeypatch.chdir(tmp_path)  # examples that write files write them here
    registered = dict(TOKENIZERS._entries) if len(TOKENIZERS) else {}
    try:
        exec(compile(code, f"{page}:block{index}", "exec"), {})
    finally:  # an example that registers a tokenizer leaves the registry as it found it
        TOKENIZERS._entries = registered


def test_docs_have_examples():
    assert len(BLOCKS) >= 3


def _anchor(title: str) -> str:
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


@pytest.mark.parametrize("page", PAGES, ids=[str(p.relative_to(ROOT)) for p in PAGES])
def test_local_links_resolve(page):
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+://", target):
            continue
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        assert file.exists(), f"{page.name}: {target}"
        assert ROOT in file.parents or file == ROOT, f"{page.name}: {target} points outside the repository"
        if anchor and file.suffix == ".md":
            titles = re.findall(r"^#+ (.*)$", file.read_text(), flags=re.M)
            assert anchor in {_anchor(t) for t in titles}, f"{page.name}: {target}"


def test_nothing_points_outside_the_repository():
    for page in PAGES:
        assert "../" + "shared" not in page.read_text(), page


NUMBER = r"\d+(?:\.\d+)?(?:e[+-]?\d+)?"


def _figures(text: str) -> tuple[set[float], set[float]]:
    """(every number, the numbers written as percentages) of a text; 4.8e-06 and 4.8e-6 are one number."""
    text = text.replace("\u2212", "-").replace("\u2009", " ")
    numbers = {float(n) for n in re.findall(NUMBER, text)}
    percents = {float(n) for n in re.findall(rf"({NUMBER})(?:\s?%)", text)}
    percents |= {float(n) for a, b in re.findall(rf"({NUMBER})[–-]({NUMBER})\s?%", text) for n in (a, b)}
    return numbers, percents


def _results_rows() -> list[tuple[str, str, list[Path]]]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Results at a glance", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or cells[0] in ("what", "---"):
            continue
        links = [(ROOT / target.partition("#")[0]).resolve() for target in re.findall(r"\]\(([^)\s#]+)", cells[2])]
        rows.append((cells[0], cells[1], links))
    return rows


ROWS = _results_rows()


@pytest.mark.parametrize(("what", "result", "links"), ROWS, ids=[what[:40] for what, _, _ in ROWS])
def test_readme_results_rows_agree_with_the_pages_they_link(what, result, links):
    """Every figure of a README results row appears in a page the row links (so the two are kept in step)."""
    assert links, what
    numbers, percents = set(), set()
    for page in links:
        n, p = _figures(page.read_text())
        numbers, percents = numbers | n, percents | p
    own_numbers, own_percents = _figures(result)
    missing = sorted(own_numbers - numbers) + [f"{p} %" for p in sorted(own_percents - percents)]
    assert not missing, f"README row {what!r}: {missing} not in {[p.name for p in links]}"


def test_the_results_table_is_checked():
    assert len(ROWS) >= 10
