"""Every snippet of the README's "Use it from Gymnasium / PettingZoo / TorchRL" section runs."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
SECTION = "## Use it from Gymnasium / PettingZoo / TorchRL"


def _snippets() -> list[str]:
    text = README.read_text()
    start = text.index(SECTION)
    end = text.find("\n## ", start + len(SECTION))
    section = text[start:end if end > 0 else None]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_section_has_a_snippet_per_framework():
    code = _snippets()
    assert len(code) == 3
    assert "gymnasium.make" in code[0] and "parallel_env" in code[1] and "torchrl_env" in code[2]


@pytest.mark.parametrize("index", [0, 1, 2], ids=["gymnasium", "pettingzoo", "torchrl"])
def test_readme_snippet_runs(index, capsys):
    pytest.importorskip(["gymnasium", "pettingzoo", "torchrl"][index])
    code = _snippets()[index]
    namespace: dict = {"__name__": "readme_snippet"}
    exec(compile(code, f"README.md snippet {index}", "exec"), namespace)
    out = capsys.readouterr().out
    assert out.strip()
    env = namespace["env"]
    env.close()
    if index == 2:
        assert "torch.Size([10, 2, 1]) torch.Size([10, 2, 1])" in out
