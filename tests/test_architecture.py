"""The layering of docs/architecture.md, checked on the source: reach <- rta <- proofs <- the
command line, with benchmarks/ beside them importing the packages and imported by none;
highway-env only under rta/highway/; proofs without the test dependency and without private
calls into rta; no import circle among rta's modules; rta's files and classes of a size one
can review."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IMPORT = re.compile(r"^\s*(?:from|import)\s+([A-Za-z_][\w.]*)", re.M)
#: ``from X import a, b`` / ``from X import (a, b, ...)``: the names, to tell a submodule ``X.a``
#: from an attribute of ``X``.
FROM_NAMES = re.compile(r"^\s*from\s+([A-Za-z_][\w.]*)\s+import\s+(\([^)]*\)|[^\n#]*)", re.M)
PACKAGES = ("reach", "rta", "proofs", "simplex_drive")

#: Files of rta/ over FILE_MAX_LINES lines or holding a class over CLASS_MAX_LINES, each with
#: the reason it may be (path -> why; a class as path::Class).
SIZE_ALLOWED: dict[str, str] = {}
FILE_MAX_LINES = 450
CLASS_MAX_LINES = 350


def _imports(pkg: str) -> dict[str, set[str]]:
    """Every module each file of ``pkg`` imports (top level and inside functions): full names
    and their top-level packages."""
    out = {}
    for f in sorted((ROOT / pkg).rglob("*.py")):
        names = set(IMPORT.findall(f.read_text()))
        out[str(f.relative_to(ROOT))] = names | {n.split(".")[0] for n in names}
    return out


def test_the_layers_point_one_way() -> None:
    for f, mods in _imports("reach").items():
        assert not mods & {"rta", "proofs", "simplex_drive"}, f
    for f, mods in _imports("rta").items():
        assert not mods & {"proofs", "simplex_drive"}, f
    for f, mods in _imports("proofs").items():
        assert "simplex_drive" not in mods, f


def test_highway_env_only_under_rta_highway() -> None:
    for pkg in ("reach", "rta", "proofs"):
        for f, mods in _imports(pkg).items():
            if f.startswith("rta/highway/"):
                continue
            assert "highway_env" not in mods, f
    assert not any(m.startswith("rta.highway") for m in IMPORT.findall((ROOT / "rta/world.py").read_text()))


def test_environment_internals_only_under_rta_highway() -> None:
    """Outside rta/highway/ nothing reaches into a highway-env environment (``env.unwrapped``,
    its road, viewer or config): the adapter's functions do."""
    for pkg in ("reach", "rta", "proofs", "simplex_drive"):
        for f in sorted((ROOT / pkg).rglob("*.py")):
            rel = str(f.relative_to(ROOT))
            if rel.startswith("rta/highway/"):
                continue
            code = "\n".join(ln.split("#")[0] for ln in f.read_text().splitlines())
            assert ".unwrapped" not in code, rel


def test_proofs_and_verify_without_hypothesis() -> None:
    code = ("import sys; sys.modules['hypothesis'] = None\n"
            "import proofs.verify, proofs.cells, proofs.po1_initial_state, proofs.po2_latency, "
            "proofs.po3_bc_invariance, proofs.po4_ac_horizon, proofs.recoverable_region, rta.registry\n"
            "from proofs.verify import controller_spec_from_name\n"
            "from rta.registry import controller_from_spec\n"
            "controller_from_spec(controller_spec_from_name('dummy-slow'))\n"
            "from simplex_drive.cli import main\n"
            "main(['verify', '--help'])\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "usage: simplex-drive verify" in r.stdout


def _code(f: Path, strings: bool = False) -> str:
    """The file without its comments and docstrings, and without its other string literals
    unless ``strings``; line numbers kept."""
    src = f.read_text()
    tree = ast.parse(src)
    lines = src.splitlines(keepends=True)
    docs = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant)}
    spans = [(n.lineno, n.col_offset, n.end_lineno, n.end_col_offset) for n in ast.walk(tree)
             if isinstance(n, ast.Constant) and isinstance(n.value, str | bytes) and (not strings or id(n) in docs)]
    out = [list(ln) for ln in lines]
    for l0, c0, l1, c1 in spans:
        assert l1 is not None and c1 is not None
        for ln in range(l0 - 1, l1):
            a = c0 if ln == l0 - 1 else 0
            b = c1 if ln == l1 - 1 else len(out[ln])
            for i in range(a, min(b, len(out[ln]))):
                if out[ln][i] != "\n":
                    out[ln][i] = " "
    return "\n".join(_uncomment("".join(ln).rstrip("\n")) for ln in out)


def _uncomment(line: str) -> str:
    """``line`` up to a ``#`` outside a string literal."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#":
            return line[:i]
    return line


def test_benchmarks_import_the_packages_and_nothing_imports_benchmarks() -> None:
    """benchmarks/ sits beside the command line: it imports reach, rta and proofs (not the
    command line's module, not the tests); no package, test or example imports it (a
    controller or a measurement the project relies on belongs in a package)."""
    assert _imports("benchmarks"), "benchmarks/ has no Python files?"
    for pkg in (*PACKAGES, "tests", "examples"):
        for f, mods in _imports(pkg).items():
            assert "benchmarks" not in mods, f"{f} imports benchmarks"
    for f, mods in _imports("benchmarks").items():
        assert not mods & {"simplex_drive", "tests"}, f"{f}: a benchmark imports the packages (reach, rta, proofs)"


PATH_TRICK = re.compile(r"\bsys\.path\.(?:insert|append|extend)\s*\(|\bsite\.addsitedir\s*\(|['\"]PYTHONPATH['\"]"
                        r"|\bsys\.path\s*(?:\+?=|\[)")


def test_benchmarks_reach_the_packages_by_a_plain_import() -> None:
    """The packages are installed: no benchmark puts the repository on ``sys.path`` or sets
    ``PYTHONPATH`` to reach them (in code; a docstring may tell how to run a script elsewhere)."""
    bad = []
    for f in sorted((ROOT / "benchmarks").rglob("*.py")):
        for i, line in enumerate(_code(f, strings=True).splitlines(), 1):
            if PATH_TRICK.search(line):
                bad.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not bad, "path tricks in benchmarks/:\n" + "\n".join(bad)


PRIVATE_CALL = re.compile(r"(?<![\w.])((?!self\b|cls\b)[A-Za-z_][\w.]*?)\.(_[a-z]\w*)\s*\(")
PRIVATE_FROM = re.compile(r"^\s*from\s+(rta(?:\.[\w.]+)?)\s+import\s+(\([^)]*\)|[^\n]*)", re.M)


def _private_uses_in_proofs() -> list[str]:
    found = []
    for f in sorted((ROOT / "proofs").rglob("*.py")):
        rel = f.relative_to(ROOT)
        code = _code(f)
        for m in PRIVATE_FROM.finditer(code):
            names = [n.strip().split(" as ")[0].strip() for n in m.group(2).strip("()").split(",")]
            for n in names:
                if n.startswith("_"):
                    found.append(f"{rel}:{code.count(chr(10), 0, m.start()) + 1}: from {m.group(1)} import {n}")
        for i, line in enumerate(code.splitlines(), 1):
            for m in PRIVATE_CALL.finditer(line):
                found.append(f"{rel}:{i}: {m.group(1)}.{m.group(2)}(")
    return found


def test_proofs_call_nothing_private_of_rta() -> None:
    """The proof obligations use rta through its public names: no ``from rta... import _x``,
    no ``obj._method(`` (on anything but ``self`` / ``cls``)."""
    found = _private_uses_in_proofs()
    assert not found, "private uses in proofs/:\n" + "\n".join(found)


def _sizes() -> list[str]:
    over = []
    for f in sorted((ROOT / "rta").rglob("*.py")):
        rel = str(f.relative_to(ROOT))
        src = f.read_text()
        n = len(src.splitlines())
        if n > FILE_MAX_LINES and rel not in SIZE_ALLOWED:
            over.append(f"{rel}: {n} lines (> {FILE_MAX_LINES})")
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.ClassDef):
                assert node.end_lineno is not None
                size = node.end_lineno - node.lineno + 1
                if size > CLASS_MAX_LINES and f"{rel}::{node.name}" not in SIZE_ALLOWED:
                    over.append(f"{rel}:{node.lineno}: class {node.name}: {size} lines (> {CLASS_MAX_LINES})")
    return over


def test_rta_files_and_classes_stay_reviewable() -> None:
    """No file of rta/ over 450 lines, no class over 350, except those SIZE_ALLOWED names with
    the reason."""
    assert all(why.strip() for why in SIZE_ALLOWED.values())
    over = _sizes()
    assert not over, "too large:\n" + "\n".join(over)


def _module_of(f: Path) -> str:
    parts = list(f.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


IMPORT_NAMES = re.compile(r"^\s*import\s+([A-Za-z_][\w.]*(?:\s+as\s+\w+)?(?:\s*,\s*[A-Za-z_][\w.]*(?:\s+as\s+\w+)?)*)",
                          re.M)


def _import_graph(pkg: str = "rta") -> dict[str, set[str]]:
    """Module -> the modules of ``pkg`` it imports (top level, inside functions and under
    ``TYPE_CHECKING`` alike). ``import X.Y`` names ``X.Y``; ``from X import a`` names the
    submodule ``X.a`` where there is one, else ``X`` (a package's ``__init__`` runs before its
    submodules, but a package importing its own submodules is no circle)."""
    files = {_module_of(f): f for f in sorted((ROOT / pkg).rglob("*.py"))}
    graph: dict[str, set[str]] = {m: set() for m in files}
    for mod, f in files.items():
        code = _code(f)
        for m in IMPORT_NAMES.finditer(code):
            for part in m.group(1).split(","):
                name = part.split(" as ")[0].strip()
                if name in files:
                    graph[mod].add(name)
        for m in FROM_NAMES.finditer(code):
            base = m.group(1)
            for n in m.group(2).strip().strip("()").split(","):
                n = n.strip().split(" as ")[0].strip()
                if not n:
                    continue
                if f"{base}.{n}" in files:
                    graph[mod].add(f"{base}.{n}")
                elif base in files:
                    graph[mod].add(base)
        graph[mod].discard(mod)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One circle per strongly connected component of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _a_circle(graph: dict[str, set[str]], comp: list[str]) -> list[str]:
    """One concrete circle inside a strongly connected component, for the message."""
    members = set(comp)
    start = comp[0]
    path, seen = [start], {start}
    while True:
        nxt = next(w for w in sorted(graph[path[-1]]) if w in members)
        if nxt in seen:
            return path[path.index(nxt):] + [nxt]
        path.append(nxt)
        seen.add(nxt)


def test_no_import_circle_among_rta_modules() -> None:
    graph = _import_graph("rta")
    assert "rta.monitor" in graph and graph["rta.controllers.orca_drive"] >= {"rta.controllers.lp2d"}
    circles = [" -> ".join(_a_circle(graph, c)) for c in _cycles(graph)]
    assert not circles, "import circles among rta's modules:\n" + "\n".join(circles)
