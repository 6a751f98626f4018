"""The README's Python example and its two setup commands stay true."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(), flags=re.S)


@pytest.mark.slow
def test_python_example_runs(capsys):
    code = _blocks("python")
    assert code, "README has no python example"
    exec(compile(code[0], "README.md", "exec"), {})
    assert "total objective" in capsys.readouterr().out


def test_ci_runs_the_readme_test_command():
    setup = _blocks("bash")[0].strip().splitlines()
    assert len(setup) == 2, "README setup must be two commands"
    test_cmd = setup[1].split("&&")[-1].strip().replace(".venv/bin/", "")
    ci = (README.parent / ".ci" / "run").read_text()
    assert test_cmd in ci, f"{test_cmd!r} is not what .ci/run runs"
