"""The README's runnable code blocks (a ```python block right after ``<!-- runnable -->``)
run as written, from the repository root, in a fresh interpreter."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"<!-- runnable -->\s*```python\n(.*?)```", re.DOTALL)


def runnable_blocks(text: str) -> list[str]:
    return BLOCK.findall(text)


def test_the_readme_marks_its_composition_example_runnable():
    blocks = runnable_blocks((ROOT / "README.md").read_text())
    assert blocks and any("load_adaptive_probe" in b for b in blocks)
    assert runnable_blocks("<!-- runnable -->\n```python\nx = 1\n```\n```python\ny\n```") == [
        "x = 1\n"
    ]


@pytest.mark.parametrize("index", range(len(runnable_blocks((ROOT / "README.md").read_text()))))
def test_readme_block_runs(index):
    code = runnable_blocks((ROOT / "README.md").read_text())[index]
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=600)  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
