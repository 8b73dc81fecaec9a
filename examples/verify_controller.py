"""Verify a controller offline: the proof obligations of Theorem 1 over cells of relative states.

    python examples/verify_controller.py [OUT_DIR]

A user's baseline controller (here a deliberately careless one that keeps full throttle) is
checked for PO3 (the BC keeps the safe set invariant) on its own and guarded by the toolkit's
certified backup, over a small grid of (gap to the leader, closing speed). Falsified cells come
with traces that replay in highway-env (the controller is named by module:attr, so its module
must be importable): ``PYTHONPATH=examples simplex-drive replay OUT_DIR/alone/traces/<file>.json``.
"""

import sys
from pathlib import Path

from proofs.cells import Region
from proofs.verify import verify
from reach import Interval


class FullThrottle:
    """The user's controller: anything with command(world) -> (accel_mps2, steering_rad)."""

    name = "full-throttle"

    def command(self, world):
        return (5.0, 0.0)

    def command_set(self, world_set):
        return Interval([5.0, 0.0], [5.0, 0.0])


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "out/verify-example"
    region = Region(kind="leader", gap_m=(0.0, 60.0, 6), rel_speed_mps=(-5.0, 15.0, 4))
    me = {"kind": "import", "path": "verify_controller:FullThrottle"}  # module:attr, as traces record it
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    for guarded in (False, True):
        rep = verify(me, ("PO3",), [region], f"{out}/{'guarded' if guarded else 'alone'}", guarded=guarded, samples=1)
        r = rep["results"]["PO3"]
        print(
            f"PO3 {'guarded by the backup' if guarded else 'alone'}: {r['proven']} proven, {r['falsified']} falsified, "
            f"{r['open']} open of {r['cells']} cells; report {out}/{'guarded' if guarded else 'alone'}/report.md"
        )
