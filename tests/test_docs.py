"""The documentation runs: every ```python block of docs/*.md and README.md, in order.

Each file's blocks share one namespace and run in an empty working directory. An HTML
comment right before a block changes what happens to it:

- ``<!-- no-run: reason -->``: not run (it needs a server or a long run); it must still
  compile and its imports must resolve. These blocks are listed below, so they stay few.
- ``<!-- needs: module -->``: run only where ``module`` can be imported.
- ``<!-- file: name.py -->``: also written to ``name.py`` (importable by later blocks and
  by the commands of the shell blocks).
- ``<!-- run: shell -->`` before a plain code block: run with bash, ``cpartnr`` being
  this interpreter's ``python -m cpartnr``.
"""

from __future__ import annotations

import ast
import asyncio
import importlib.util
import inspect
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [*sorted((ROOT / "docs").glob("*.md")), ROOT / "README.md"]
NO_RUN = {
    ("llm.md", "starts the embedded llama.cpp server and plays a whole LLM episode"),
    ("env.md", "reads the keyboard"),
}
"""Every block that is not run, with its reason."""
_MARK = re.compile(r"<!--\s*(no-run|needs|file|run):\s*(.*?)\s*-->")


@dataclass(frozen=True)
class Block:
    """One fenced code block and the marks before it."""

    lang: str
    code: str
    line: int
    marks: dict[str, str]


def blocks(path: Path) -> list[Block]:
    """The fenced code blocks of a markdown file, each with the marks right before it."""
    out: list[Block] = []
    lines = path.read_text(encoding="utf-8").splitlines()
    marks: dict[str, str] = {}
    i = 0
    while i < len(lines):
        line = lines[i]
        found = _MARK.fullmatch(line.strip())
        if found:
            marks[found.group(1)] = found.group(2)
        elif line.lstrip().startswith("```"):
            indent = len(line) - len(line.lstrip())
            lang = line.strip()[3:].strip()
            start, body = i + 1, []
            i += 1
            while i < len(lines) and not lines[i].strip().startswith("```"):
                body.append(lines[i][indent:])
                i += 1
            out.append(Block(lang, "\n".join(body) + "\n", start, marks))
            marks = {}
        elif line.strip():
            marks = {}
        i += 1
    return out


def _execute(code: str, namespace: dict[str, object], name: str) -> None:
    compiled = compile(code, name, "exec", flags=ast.PyCF_ALLOW_TOP_LEVEL_AWAIT)
    if compiled.co_flags & inspect.CO_COROUTINE:
        asyncio.run(eval(compiled, namespace))
    else:
        exec(compiled, namespace)


def _imports_only(code: str, name: str) -> None:
    tree = ast.parse(code, name)
    imports = [node for node in tree.body if isinstance(node, ast.Import | ast.ImportFrom)]
    exec(compile(ast.Module(body=imports, type_ignores=[]), name, "exec"), {})


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def _shell(code: str, cwd: Path) -> None:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join((str(cwd), str(ROOT))))
    script = f'set -e\ncpartnr() {{ "{sys.executable}" -m cpartnr "$@"; }}\n{code}'
    done = subprocess.run(
        ["bash", "-c", script], cwd=cwd, env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, f"{code}\n{done.stdout}\n{done.stderr}"


@pytest.mark.parametrize("path", DOCS, ids=[p.name for p in DOCS])
def test_every_python_block_runs(
    path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import cpartnr.api
    from cpartnr.agents import registry

    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    # A block may register an agent kind; it must not outlive the block's file.
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    monkeypatch.setattr(registry, "_SOURCES", dict(registry._SOURCES))
    monkeypatch.setattr(cpartnr.api, "_CUSTOM", set(cpartnr.api._CUSTOM))
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for block in blocks(path):
        name = f"{path.name}:{block.line}"
        if block.marks.get("run") == "shell":
            _shell(block.code, tmp_path)
            continue
        if block.lang != "python":
            continue
        if "no-run" in block.marks:
            assert (path.name, block.marks["no-run"]) in NO_RUN, name
            _imports_only(block.code, name)
            continue
        if "needs" in block.marks and not _importable(block.marks["needs"]):
            continue  # the module this block shows is not in this installation yet
        if "file" in block.marks:
            (tmp_path / block.marks["file"]).write_text(block.code, encoding="utf-8")
        _execute(block.code, namespace, name)


def test_the_blocks_that_do_not_run_are_few_and_listed() -> None:
    found = {
        (path.name, block.marks["no-run"])
        for path in DOCS
        for block in blocks(path)
        if "no-run" in block.marks
    }
    assert found == NO_RUN
    assert len(NO_RUN) <= 3


def test_the_tutorial_is_there_and_runs_the_cli() -> None:
    tutorial = blocks(ROOT / "docs" / "tutorial.md")
    python = [b for b in tutorial if b.lang == "python"]
    assert len(python) >= 4
    assert python[0].marks.get("file") == "explorer.py"
    assert len(python[0].code.splitlines()) <= 30
    shell = [b for b in tutorial if b.marks.get("run") == "shell"]
    assert any("--robot explorer:Explorer" in b.code for b in shell)
    assert any("pandas.read_json" in b.code for b in python)
    assert any(b.marks.get("needs") == "cpartnr.env" for b in python)


def test_marks_are_read_right_before_a_block(tmp_path: Path) -> None:
    doc = tmp_path / "d.md"
    doc.write_text(
        "<!-- no-run: slow -->\n\n```python\nx = 1\n```\n\ntext\n\n```python\ny = 2\n```\n"
        "<!-- needs: cpartnr.env -->\n<!-- file: m.py -->\n```python\nz = 3\n```\n"
    )
    found = blocks(doc)
    assert [b.marks for b in found] == [
        {"no-run": "slow"},
        {},
        {"needs": "cpartnr.env", "file": "m.py"},
    ]
    assert [b.code for b in found] == ["x = 1\n", "y = 2\n", "z = 3\n"]
