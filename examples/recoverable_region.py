"""The recoverable region phi_rec of a policy, beside what simulation shows.

    python examples/recoverable_region.py [OUT_DIR]

Definition 1's phi_rec for the shipped attention PPO as the AC, over (gap to the leader, closing
speed), computed with the monitor's reachable sets and compared with highway-env runs from the
same states (one period of the PPO, then ORCA-Drive guarded by the backup while the leader
brakes as hard as assumed). A computed point that fails in simulation would be a soundness bug.
"""

import sys

from proofs.cells import Region
from proofs.recoverable_region import recoverable_region

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "out/recoverable-example"
    region = Region(kind="leader", gap_m=(0.0, 60.0, 1), rel_speed_mps=(-10.0, 15.0, 1))
    res = recoverable_region(region, {"kind": "ppo"}, gaps=9, rel_speeds=6, out_dir=out)
    print(f"{res['in_phi_safe']} states in phi_safe: {res['computed_recoverable']} in the computed phi_rec, "
          f"{res['simulated_recoverable']} recovered in simulation, {res['unsound_points']} unsound, "
          f"completeness {res['completeness']:.0%}; picture {out}/recoverable_leader.png")
