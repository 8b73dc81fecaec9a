"""Time the default PO3 verification sweep (ORCA-Drive guarded, both default regions) with 1
and with 2 workers, in the same run.

    python benchmarks/verify_timing.py [--json docs/verification/timing.json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--workers", default="1,2")
    args = ap.parse_args(argv)
    from proofs.verify import verify

    rows = []
    for w in [int(x) for x in args.workers.split(",")]:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            rep = verify("orca-drive", ("PO3",), None, Path(tmp), workers=w, progress=False)
            rows.append(
                {
                    "workers": w,
                    "wall_s": round(time.perf_counter() - t0, 1),
                    "cells": rep["results"]["PO3"]["cells"],
                    "proven": rep["results"]["PO3"]["proven"],
                    "falsified": rep["results"]["PO3"]["falsified"],
                }
            )
        print(rows[-1], flush=True)
    if len(rows) > 1:
        print(
            f"speed-up {rows[0]['wall_s'] / rows[-1]['wall_s']:.2f}x from {rows[0]['workers']} to "
            f"{rows[-1]['workers']} workers"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
