"""The registry and the evaluation package, layered: no import circle through them (every
import counted, those inside functions too), nothing of the package importing its old shims,
and each file of rta/eval/ within the size the architecture allows."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent.parent
#: the modules of this layer (the registry, the monitor as a controller, the evaluation)
MINE = ("rta.registry", "rta.simplex", "rta.controllers.simple", "rta.controllers.base", "rta.highway.scenarios",
        "rta.parallel", "rta.render", "rta.snapshot", "rta.evaluation", "rta.campaign")
SHIMS = ("rta.evaluation", "rta.campaign")


def _module(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _graph() -> dict[str, set[str]]:
    """Each rta module's imports of rta modules, those inside functions and under TYPE_CHECKING
    too: ``from pkg import name`` is an edge to ``pkg.name`` where that is a module, else to
    ``pkg`` (a package's name resolved to its __init__)."""
    mods = {_module(f): f for f in (ROOT / "rta").rglob("*.py")}
    out: dict[str, set[str]] = {}
    for m, f in mods.items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for a in node.names:
                    sub = f"{node.module}.{a.name}"
                    deps.add(sub if sub in mods else node.module)
        out[m] = {n for n in deps if n in mods and n != m}
    return out


def _mine(m: str) -> bool:
    return m in MINE or m == "rta.eval" or m.startswith("rta.eval.")


def _cycles_through_mine(g: dict[str, set[str]]) -> list[list[str]]:
    """Every import circle that passes through a module of this layer (one path each)."""
    found = []
    for start in sorted(m for m in g if _mine(m)):
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in g.get(node, ()):
                if nxt == start:
                    found.append([*path, start])
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, [*path, nxt]))
    return found


def test_no_import_circle_through_the_registry_or_the_evaluation() -> None:
    g = _graph()
    assert _cycles_through_mine(g) == []
    # the registry imports nothing of the evaluation, at any depth
    reach, todo = set(), ["rta.registry"]
    while todo:
        for n in g.get(todo.pop(), ()):
            if n not in reach:
                reach.add(n)
                todo.append(n)
    assert not {m for m in reach if m.startswith("rta.eval") or m in SHIMS}, sorted(reach)


def test_the_circle_detector_sees_a_circle() -> None:
    g = _graph()
    g["rta.registry"] = {*g["rta.registry"], "rta.eval.campaign"}  # the old registry -> evaluation edge
    assert any("rta.registry" in c for c in _cycles_through_mine(g))


def test_nothing_of_the_package_imports_the_old_shims() -> None:
    g = _graph()
    users = sorted(m for m, deps in g.items() if deps & set(SHIMS) and m not in SHIMS)
    assert users == [], users


def test_files_and_classes_of_the_layer_within_the_limits() -> None:
    files = [*(ROOT / "rta" / "eval").glob("*.py"),
             *(ROOT / (m.replace(".", "/") + ".py") for m in MINE)]
    for f in files:
        text = f.read_text()
        assert len(text.splitlines()) <= 450, f
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.ClassDef):
                assert node.end_lineno - node.lineno + 1 <= 350, (f, node.name)


def test_the_registry_loads_without_the_evaluation() -> None:
    code = ("import sys\nimport rta.registry, proofs.verify\n"
            "bad = [m for m in sys.modules if m.startswith('rta.eval') or m in ('rta.evaluation', 'rta.campaign')]\n"
            "assert not bad, bad\n"
            "from rta.registry import make\nmake('simplex/dummy-slow')\n"
            "bad = [m for m in sys.modules if m.startswith('rta.eval') or m in ('rta.evaluation', 'rta.campaign')]\n"
            "assert not bad, bad\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
