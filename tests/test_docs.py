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
