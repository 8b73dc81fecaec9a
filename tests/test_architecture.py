"""The layering of docs/architecture.md, checked on the source: reach <- rta <- proofs <- the
command line, highway-env only under rta/highway/, proofs without the test dependency."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
IMPORT = re.compile(r"^\s*(?:from|import)\s+([A-Za-z_][\w.]*)", re.M)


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
