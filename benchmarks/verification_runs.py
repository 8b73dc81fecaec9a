"""Re-run the verification runs recorded in ``docs/verification/commands.json`` (each run's
command, its wall time on this machine and a note), then regenerate nothing: run
``simplex-drive report --verification docs/verification`` afterwards for ``docs/verification.md``.

    python benchmarks/verification_runs.py [--only orca-drive,recoverable] [--note TEXT]

Each run's output folder is replaced (the verify commands resume otherwise).
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
COMMANDS = ROOT / "docs" / "verification" / "commands.json"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="comma-separated run names (default: all)")
    ap.add_argument("--note", default="", help="recorded with each run's wall time (what else shared the cores)")
    args = ap.parse_args(argv)
    runs = json.loads(COMMANDS.read_text())
    names = list(runs) if args.only is None else [n.strip() for n in args.only.split(",")]
    unknown = [n for n in names if n not in runs]
    if unknown:
        print(f"verification_runs: unknown runs {unknown}; expected some of {sorted(runs)}", file=sys.stderr)
        return 2
    failed = 0
    for name in names:
        cmd = runs[name]["command"]
        out = shlex.split(cmd)[shlex.split(cmd).index("--out") + 1] if "--out" in cmd else None
        if out:
            shutil.rmtree(ROOT / out, ignore_errors=True)
        t0 = time.perf_counter()
        r = subprocess.run(cmd, shell=True, cwd=ROOT)
        wall = round(time.perf_counter() - t0, 2)
        failed += r.returncode != 0
        runs = json.loads(COMMANDS.read_text())  # other runs may have updated it meanwhile
        runs[name] = {"command": cmd, "wall_s": wall, "note": args.note, "exit_status": r.returncode}
        COMMANDS.write_text(json.dumps(runs, indent=1) + "\n")
        print(f"{name}: exit {r.returncode}, {wall} s", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
