"""Installing from a checkout leaves the checkout as it was, and the wheel carries the package's data files."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _untracked(root: Path) -> set[str]:
    out = subprocess.run(["git", "status", "--porcelain", "--ignored", "--untracked-files=normal"], cwd=root,
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    return {line[3:] for line in out.splitlines() if line.startswith(("??", "!!"))}


@pytest.mark.slow
@pytest.mark.parametrize("project", [".", "plugins/lerobot"])
def test_building_a_wheel_writes_nothing_into_the_checkout(tmp_path, project):
    """What ``pip install .`` does first: build a wheel from the folder (hatchling, in a temporary folder)."""
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    before = _untracked(ROOT)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp_path), project],
                   cwd=ROOT, check=True, capture_output=True, timeout=600)  # fmt: skip
    new = sorted(p for p in _untracked(ROOT) - before if "__pycache__" not in p)
    assert new == [], new
    (wheel,) = tmp_path.glob("*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    if project == ".":
        assert "beast/envs/metaworld_tasks.json" in names and "beast/cli/__init__.py" in names
    else:
        entry_points = next(n for n in names if n.endswith("entry_points.txt"))
        text = zipfile.ZipFile(wheel).read(entry_points).decode()
        assert "[beast.policy_factories]" in text and "lerobot = lerobot_policy_beast.beast_eval:load" in text
