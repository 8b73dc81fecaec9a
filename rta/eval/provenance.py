"""Where a result came from: the stamp every campaign output carries.

:func:`stamp` records the git commit of the code that ran (and whether its tree had
uncommitted changes, listing those under the measuring packages), the package version, the
Python version, the time, and the campaign's configuration with its hash
(:func:`config_hash`: SHA-256 of the configuration as canonical JSON, 16 hex digits), so two
outputs of the same configuration can be told apart from two of different ones.

A stamp written later for a campaign that ran without one says so (``added_afterwards``) and
records only what is known (:func:`stamp_afterwards`).
"""

from __future__ import annotations

import hashlib
import json
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

__all__ = ["stamp", "stamp_afterwards", "config_hash", "git_state", "package_version", "CODE_PATHS",
           "changed_since"]

#: the packages whose code decides what a campaign measures
CODE_PATHS = ("rta", "reach", "proofs")
_ROOT = Path(__file__).resolve().parent.parent.parent


def config_hash(config: Any) -> str:
    """SHA-256 of ``config`` as canonical JSON (sorted keys, no spaces), first 16 hex digits."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _git(*args: str, root: Path = _ROOT) -> str | None:
    try:
        r = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout if r.returncode == 0 else None


def git_state(root: Path | None = None) -> dict[str, Any]:
    """``commit`` (None outside a git checkout), ``dirty`` (tracked files changed) and
    ``dirty_code`` (those under :data:`CODE_PATHS`, at most 50)."""
    root = _ROOT if root is None else Path(root)
    head = _git("rev-parse", "HEAD", root=root)
    if head is None:
        return {"commit": None, "dirty": None, "dirty_code": None}
    status = _git("status", "--porcelain", "--untracked-files=no", root=root) or ""
    paths = [ln[3:].strip() for ln in status.splitlines() if ln.strip()]
    code = [p for p in paths if p.split("/", 1)[0] in CODE_PATHS]
    return {"commit": head.strip(), "dirty": bool(paths), "dirty_code": code[:50]}


def package_version() -> str | None:
    try:
        from importlib.metadata import version

        return version("simplex-drive")
    except Exception:  # not installed as a distribution
        return None


def stamp(config: dict[str, Any], *, root: Path | None = None) -> dict[str, Any]:
    """The provenance of an output made now from ``config``."""
    return {"kind": "provenance", **git_state(root), "version": package_version(),
            "python": platform.python_version(), "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "config_hash": config_hash(config), "config": config, "added_afterwards": False}


def stamp_afterwards(config: dict[str, Any], commit: str | None, how_known: str) -> dict[str, Any]:
    """A stamp added to an output that ran without one: ``commit`` as far as it is known and
    ``how_known`` (where that commit was recorded); no tree state, no time of the run."""
    return {"kind": "provenance", "commit": commit, "dirty": None, "dirty_code": None, "version": None,
            "python": None, "created_utc": None, "config_hash": config_hash(config), "config": config,
            "added_afterwards": True, "how_known": how_known,
            "stamped_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}


def changed_since(commit: str, root: Path | None = None) -> list[str] | None:
    """The files under :data:`CODE_PATHS` that differ between ``commit`` and ``HEAD`` (``None``
    when git cannot tell: no checkout, an unknown commit)."""
    root = _ROOT if root is None else Path(root)
    out = _git("diff", "--name-only", commit, "HEAD", "--", *CODE_PATHS, root=root)
    return None if out is None else [ln for ln in out.splitlines() if ln.strip()]
