"""Every Python block of the README runs as written, with its ``learn`` budgets cut to 200 steps."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.DOTALL)
BUDGET = re.compile(r"\.learn\(([0-9_]+)")


def test_the_readme_has_python_blocks():
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_block_runs(index, tmp_path, monkeypatch, capsys, quiet_sb3_shape_warnings):
    code = BUDGET.sub(".learn(200", BLOCKS[index])
    monkeypatch.chdir(tmp_path)
    exec(compile(code, f"README.md python block {index}", "exec"), {"__name__": "__readme__"})
    assert capsys.readouterr().out.strip(), "every block prints what it shows"
