"""Run the Theorem 1 property suite under the ``slow`` hypothesis profile and report it.

    python benchmarks/property_campaign.py [--factor 20] [--json docs/bench/property_campaign.json]

Runs ``tests/rta/test_simplex_properties.py`` with ``HYPOTHESIS_PROFILE=slow`` and
``RTA_SLOW_FACTOR=factor`` (each property's CI budget times the factor), collects every
checked trace from ``RTA_TRACE_LOG`` and prints: examples (traces) per property kind,
decisions checked, decisions in BC, failures, wall time.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--factor", type=int, default=20)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if args.factor < 1:
        print("property_campaign: expected --factor >= 1", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "traces.jsonl"
        env = dict(os.environ, HYPOTHESIS_PROFILE="slow", RTA_SLOW_FACTOR=str(args.factor), RTA_TRACE_LOG=str(log))
        t0 = time.perf_counter()
        r = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/rta/test_simplex_properties.py"],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - t0
        rows = [json.loads(ln) for ln in log.read_text().splitlines()] if log.exists() else []
    kinds = Counter(row["spec"]["advanced"]["kind"] for row in rows)
    disturbed = sum(
        1
        for row in rows
        if any(
            v not in (0, 0.0, None)
            for k, v in row["spec"]["disturbance"].items()
            if k != "seed" and k != "brake_accel_mps2"
        )
    )
    report = {
        "factor": args.factor,
        "pytest_summary": (r.stdout.strip().splitlines() or [""])[-1],
        "pytest_exit": r.returncode,
        "traces": len(rows),
        "traces_failed": sum(1 for row in rows if not row["ok"]),
        "traces_by_ac_kind": dict(kinds),
        "traces_disturbed": disturbed,
        "decisions_checked": sum(row["decisions"] for row in rows),
        "decisions_in_bc": sum(row["bc"] for row in rows),
        "densities": dict(Counter(str(row["spec"]["density"]) for row in rows)),
        "horizons": dict(Counter(str(row["spec"]["horizon_periods"]) for row in rows)),
        "trace_seconds_total": round(sum(row["seconds"] for row in rows), 1),
        "wall_s": round(wall, 1),
    }
    print(json.dumps(report, indent=1))
    if r.returncode != 0:
        print(r.stdout[-4000:])
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    return r.returncode


if __name__ == "__main__":
    raise SystemExit(main())
