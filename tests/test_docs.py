"""Every code block of README.md and docs/*.md runs (issue 19).

The convention (README, "Tests") and what this file checks:

* ```python blocks run, in order, one namespace per document (like a notebook), in a
  scratch folder that holds the repo's sample_data/ and configs/.
* ```sh blocks are commands: each line (continued with a trailing backslash, comments
  stripped) runs through the shell in the same scratch folder, in order, and must exit 0.
  ``roughcontact`` is this checkout (``python -m roughcli``).
* ```console blocks are transcripts: the lines after a ``$ `` prompt run like ```sh
  lines; the other lines are the output shown and are not compared (tables carry times).
* ```text (or no language) blocks are not run: synopses with placeholders, recipes for
  other machines (a Dask scheduler), file layouts.
* ```toml blocks are parsed (tomllib) and, when they look like a run config (they have a
  [body1], [loading], ... table), loaded by the config reader.

Commands that take more than a few seconds (areal solves of the 702^2 sample, sweeps,
batches) run under ``@pytest.mark.slow`` (make test-all); the fast ones every time.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOCS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
FENCE = re.compile(r"^```([A-Za-z0-9_+-]*)[^\n]*\n(.*?)^```[ \t]*$", re.M | re.S)
#: A command with one of these in it runs only under the slow marker (seconds to minutes).
SLOW_MARKS = ("--areal", "sweep ", "batch ", "--all-sections", "--every", "verify",
              "benchmarks/", "make ")
RUNNABLE = {"python", "sh", "console", "toml"}
NOT_RUN = {"", "text"}


def blocks(path: Path):
    """(language, code, line number) of every fenced block of ``path``."""
    text = path.read_text(encoding="utf-8")
    for m in FENCE.finditer(text):
        yield m.group(1).lower(), m.group(2), text.count("\n", 0, m.start()) + 1


def shell_lines(lang: str, code: str) -> list[str]:
    """The commands of a ```sh or ```console block (continuations joined)."""
    out, pending = [], ""
    for raw in code.splitlines():
        line = raw.rstrip()
        if lang == "console":
            if not pending and not line.startswith("$ "):
                continue  # output shown in the transcript
            line = line[2:] if not pending else line
        if not pending and (not line.strip() or line.lstrip().startswith("#")):
            continue
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        out.append(pending + line)
        pending = ""
    return out


def _scratch(tmp: Path) -> dict:
    """A folder with sample_data/ and configs/, out/ and a ``roughcontact`` of this tree."""
    for name in ("sample_data", "configs"):
        shutil.copytree(REPO / name, tmp / name)
    (tmp / "out").mkdir()
    bin_dir = tmp / ".bin"
    bin_dir.mkdir()
    shim = bin_dir / "roughcontact"
    shim.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m roughcli "$@"\n')
    shim.chmod(0o755)
    env = dict(os.environ, PYTHONPATH=str(REPO), MPLBACKEND="Agg",
               PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    env.pop("COLUMNS", None)
    return env


def _cases():
    fast, slow = [], []
    for path in DOCS:
        commands = []
        for lang, code, line in blocks(path):
            if lang in ("sh", "console"):
                commands += [(line, c) for c in shell_lines(lang, code)]
        if not commands:
            continue
        name = path.relative_to(REPO).as_posix()
        heavy = any(mark in c for _, c in commands for mark in SLOW_MARKS)
        (slow if heavy else fast).append(pytest.param(path, commands, id=name))
    return fast, slow


FAST_DOCS, SLOW_DOCS = _cases()


def test_every_block_has_a_known_language():
    unknown = [(p.name, line, lang) for p in DOCS for lang, _, line in blocks(p)
               if lang not in RUNNABLE | NOT_RUN]
    assert not unknown, f"fenced blocks in a language this test does not know: {unknown}"


def _run_commands(path, commands, tmp_path):
    env = _scratch(tmp_path)
    for line, command in commands:
        run = subprocess.run(command, shell=True, cwd=tmp_path, env=env, capture_output=True,
                             text=True, timeout=900)
        assert run.returncode == 0, (f"{path.name}:{line}: `{command}` exited "
                                     f"{run.returncode}:\n{run.stderr[-2000:]}")


@pytest.mark.parametrize("path, commands", FAST_DOCS)
def test_shell_blocks_run(path, commands, tmp_path):
    _run_commands(path, commands, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("path, commands", SLOW_DOCS)
def test_heavy_shell_blocks_run(path, commands, tmp_path):
    _run_commands(path, commands, tmp_path)


@pytest.mark.parametrize("path", [p for p in DOCS
                                  if any(lang == "python" for lang, _, _ in blocks(p))],
                         ids=lambda p: p.relative_to(REPO).as_posix())
def test_python_blocks_run(path, tmp_path, monkeypatch):
    _scratch(tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__docs__"}
    for lang, code, line in blocks(path):
        if lang == "python":
            exec(compile("\n" * (line) + code, str(path), "exec"), namespace)  # noqa: S102


def test_toml_blocks_parse_and_configs_load(tmp_path):
    from roughcli.config import build_config

    for path in DOCS:
        for lang, code, line in blocks(path):
            if lang != "toml":
                continue
            data = tomllib.loads(code)
            if {"body1", "body2", "loading", "solver", "input", "sections"} & set(data):
                cfg = tmp_path / f"{path.stem}-{line}.toml"
                cfg.write_text(code)
                build_config(cfg)
