"""The README as a user reads it: its Python runs as pasted, its parameter table is Params."""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import pytest

import rvp_pymunk as rvp

ROOT = Path(__file__).parent.parent
README = (ROOT / "README.md").read_text(encoding="utf-8")


def _python_blocks() -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", README, flags=re.S | re.M)


def test_readme_has_python_blocks() -> None:
    assert len(_python_blocks()) >= 1


def test_readme_python_runs_as_pasted(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)  # the README's relative paths (scenes/...) are from the repo root
    namespace: dict[str, object] = {"__name__": "__readme__"}
    for k, block in enumerate(_python_blocks()):
        exec(compile(block, f"README.md python block {k}", "exec"), namespace)
    assert os.getcwd() == str(ROOT)


def _table() -> dict[str, str]:
    section = README.split("## Parameters", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for line in section.splitlines():
        m = re.match(r"^\| `(\w+)` \|[^|]*\| ([^|]*) \|", line)
        if m:
            rows[m.group(1)] = m.group(2).strip()
    return rows


def _readme_value(text: str) -> object:
    if text in ("auto", "none"):
        return None
    if text in ("True", "False"):
        return text == "True"
    return float(text.replace(",", ""))


def test_readme_parameter_table_is_params() -> None:
    rows = _table()
    fields = {f.name: f.default for f in dataclasses.fields(rvp.Params)}
    assert set(rows) == set(fields), (set(rows) ^ set(fields))
    for name, default in fields.items():
        assert _readme_value(rows[name]) == default, f"README says {name} = {rows[name]}, " \
            f"Params() has {default!r}"
