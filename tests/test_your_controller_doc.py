"""docs/your_controller.md is executed: its files are written to a fresh directory and its
commands run there (the user's module on the import path through the current directory)."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parent.parent / "docs" / "your_controller.md"


def _blocks(text: str) -> tuple[dict[str, str], list[str]]:
    """Fenced blocks after a paragraph starting 'File `NAME`' (written to NAME) or reading
    'Run:' (bash: one command a line)."""
    files: dict[str, str] = {}
    commands: list[str] = []
    para: list[str] = []
    last: list[str] = []  # the last paragraph before a blank line
    lines = text.split("\n")
    i = 0
    while i < len(lines):
        ln = lines[i]
        if ln.startswith("```"):
            lang = ln[3:].strip()
            j = i + 1
            while not lines[j].startswith("```"):
                j += 1
            body = "\n".join(lines[i + 1: j]) + "\n"
            lead = " ".join(para or last).strip()
            name = re.match(r"File `([\w./-]+)`", lead)
            if name:
                files[name.group(1)] = body
            elif lead == "Run:" and lang == "bash":
                commands += [c for c in body.splitlines() if c.strip()]
            para, last, i = [], [], j + 1
            continue
        if ln.strip():
            para.append(ln)
        elif para:
            last, para = para, []
        i += 1
    return files, commands


def test_the_worked_example_runs(tmp_path) -> None:
    files, commands = _blocks(DOC.read_text())
    assert {"mybc.py", "region.json", "trace.json", "test_mybc.py"} <= set(files) and len(commands) >= 7
    for name, body in files.items():
        (tmp_path / name).write_text(body)
    for cmd in commands:
        argv = shlex.split(cmd)
        if argv[0] == "simplex-drive":
            argv = [sys.executable, "-m", "simplex_drive.cli", *argv[1:]]
        elif argv[0] == "python":
            argv = [sys.executable, *argv[1:]]
        r = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, (cmd, r.stdout[-1500:], r.stderr[-1500:])
    report = (tmp_path / "out" / "verify" / "report.md").read_text()
    assert "**PO3**" in report and "certificates rest on" in report
    assert (tmp_path / "out" / "episode.gif").stat().st_size > 1000
    assert (tmp_path / "out" / "trace.gif").stat().st_size > 1000
    assert "mybc:BrakeIfClose" in (tmp_path / "out" / "table1" / "table1.md").read_text()
