"""PO3 and PO4 over cells, the verification report, the recoverable region: each checker
certifies a case known to be safe and finds a planted counterexample whose trace replays."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from proofs import po3_bc_invariance as po3
from proofs import po4_ac_horizon as po4
from proofs.cells import Cell, Region
from proofs.recoverable_region import recoverable_region
from proofs.verify import verify
from reach.errors import InvalidInputError
from rta.trace import Trace, run_trace

LEADER = Region(kind="leader", gap_m=(0.0, 60.0, 6), rel_speed_mps=(-5.0, 15.0, 4))
FAR = Cell(5, 0, (50.0, 60.0), (-5.0, 0.0))  # a leader 50-60 m ahead, as fast or faster
NEAR = Cell(0, 3, (0.0, 10.0), (10.0, 15.0))  # 0-10 m behind a leader, closing at 10-15 m/s
BAD = {"kind": "import", "path": "tests.proofs.planted:IntoLeader"}


def test_po3_proves_a_far_cell_for_the_guarded_bc() -> None:
    ok, detail = po3.prove_cell(FAR, LEADER, {"kind": "orca-drive"}, guarded=True)
    assert ok, detail


def test_po3_cannot_prove_a_hopeless_cell() -> None:
    ok, _ = po3.prove_cell(NEAR, LEADER, {"kind": "orca-drive"}, guarded=True)
    assert not ok


def test_po3_falsifies_a_bc_that_accelerates_into_the_leader_with_a_replayable_collision() -> None:
    cell = Cell(2, 0, (20.0, 30.0), (-5.0, 0.0))
    tr = po3.falsify_cell(cell, LEADER, BAD, guarded=False)
    assert tr is not None
    out = run_trace(Trace.from_dict(json.loads(tr.to_json())))
    assert not out.ok and out.collided and out.ego_caused
    # the same cell for the guarded ORCA-Drive: no counterexample from certified states
    assert po3.falsify_cell(cell, LEADER, {"kind": "orca-drive"}, guarded=True, samples=2) is None


def test_po3_literal_premise_is_falsified_for_every_bc() -> None:
    """phi_safe itself is not invariant: 5-10 m behind a leader closing at 10-15 m/s."""
    tr = po3.falsify_cell(Cell(0, 3, (5.0, 10.0), (10.0, 15.0)), LEADER, {"kind": "orca-drive"}, guarded=True,
                          samples=0, premise="phi_safe")
    assert tr is not None


def test_po4_proves_a_constant_ac_far_from_the_leader_and_falsifies_full_throttle() -> None:
    slow = {"kind": "constant", "name": "dummy-slow", "accel": 0.5, "steering": 0.0}
    at15 = Region(kind="leader", gap_m=(0.0, 60.0, 6), rel_speed_mps=(-5.0, 15.0, 4), ego_speed_mps=15.0)
    ok, detail = po4.prove_cell(FAR, at15, slow, horizon_periods=4)
    assert ok and "lands in the certified set" in detail, detail
    # full throttle from states the monitor puts in phi_rec with k = 1 stays safe for one
    # period (PO4 holds by construction for k = 1) ...
    assert po4.falsify_cell(Cell(3, 1, (30.0, 40.0), (0.0, 5.0)), LEADER, BAD, horizon_periods=1, samples=1) is None


def test_po4_needs_the_landing_set_certified() -> None:
    """Theorem 1 as the monitor runs needs R(cell, AC, kΔt) to land in Cert, not only in
    phi_safe: full throttle for two periods 20-30 m behind a leader is safe for those periods
    and not certified after them."""
    at15 = Region(kind="leader", gap_m=(0.0, 60.0, 6), rel_speed_mps=(-5.0, 15.0, 4), ego_speed_mps=15.0)
    full = {"kind": "constant", "name": "full", "accel": 5.0, "steering": 0.0}
    ok, detail = po4.prove_cell(Cell(2, 1, (20.0, 30.0), (0.0, 5.0)), at15, full, horizon_periods=2)
    assert not ok and "in phi_safe but not certified" in detail, detail


def test_po3_says_which_part_a_certificate_rests_on() -> None:
    """The controller is read: a constant braking BC whose command set is recoverable carries
    its own certificate; ORCA-Drive's structural command set (a in [-5, 0.5]) carries it with a
    leader 50-60 m ahead as fast as the ego, not with one closing at 5-10 m/s: the backup does."""
    brake = {"kind": "constant", "name": "brake", "accel": -5.0, "steering": 0.0}
    ok, detail = po3.prove_cell(FAR, LEADER, brake, guarded=True)
    assert ok and detail.startswith("rests on the controller"), detail
    ok, detail = po3.prove_cell(FAR, LEADER, {"kind": "orca-drive"}, guarded=True)
    assert ok and detail.startswith("rests on the controller"), detail
    closing = Cell(5, 2, (50.0, 60.0), (5.0, 10.0))
    ok, detail = po3.prove_cell(closing, LEADER, {"kind": "orca-drive"}, guarded=True)
    assert ok and detail.startswith("rests on the backup") and "command set a [" in detail, detail


def test_off_centre_cells_cover_their_ranges() -> None:
    """A region's fixed coordinates given as ranges: the cell's world set covers every sampled
    world, the samples reach the range ends, and bad ranges are typed errors."""
    reg = Region(kind="leader", gap_m=(10.0, 30.0, 1), rel_speed_mps=(0.0, 5.0, 1), ego_heading_rad=(-0.05, 0.05),
                 ego_offset_m=(-0.4, 0.4), other_offset_m=(-0.5, 0.5))
    cell = reg.cells()[0]
    ws = cell.world_set(reg)
    ws_pad = ws.position_error_m
    worlds = cell.samples(reg, 6, __import__("numpy").random.default_rng(0))
    headings = {round(w.ego.heading_rad, 3) for w in worlds}
    assert {-0.05, 0.05} <= headings
    for w in worlds:
        e, o = w.ego, w.others[0]
        assert ws.ego_set.lower[1] - 1e-9 <= e.y_m <= ws.ego_set.upper[1] + 1e-9
        assert ws.ego_set.lower[2] - 1e-9 <= e.heading_rad <= ws.ego_set.upper[2] + 1e-9
        assert (
            abs(o.y_m - ws.nominal.others[0].y_m) <= ws_pad + 1e-9
            and abs(o.x_m - ws.nominal.others[0].x_m) <= ws_pad + 1e-9
        )
    with pytest.raises(InvalidInputError, match="ego_offset_m"):
        Region(ego_offset_m=(0.4, -0.4))
    with pytest.raises(InvalidInputError, match="other_offset_m"):
        Region.from_dict({"other_offset_m": [0.5]})


def test_verify_writes_the_report_and_replayable_traces(tmp_path) -> None:
    region = Region(kind="leader", gap_m=(0.0, 40.0, 2), rel_speed_mps=(-5.0, 15.0, 2))
    rep = verify(BAD, ("PO3",), [region], tmp_path, guarded=False, samples=1, progress=False)
    r = rep["results"]["PO3"]
    assert r["cells"] == 4 and r["falsified"] >= 1 and not r["holds"]
    for name in ("report.json", "report.md", "map_PO3_leader.png"):
        assert (tmp_path / name).exists()
    md = (tmp_path / "report.md").read_text()
    assert (
        "collision with vehicle" in md and "Evidence: set-based proof per proven cell" in md
    )  # the violation is named
    trace = sorted((tmp_path / "traces").glob("*.json"))[0]
    cli = subprocess.run(
        [sys.executable, "-m", "simplex_drive.cli", "replay", str(trace)], capture_output=True, text=True
    )
    assert cli.returncode == 1 and "VIOLATION" in cli.stdout and "collision" in cli.stdout
    with pytest.raises(InvalidInputError, match="obligations"):
        verify("orca-drive", ("PO9",), [region], tmp_path)
    with pytest.raises(InvalidInputError, match=r"verify: expected one of .*ppo-shield.*got 'no-such-controller'"):
        verify("no-such-controller", ("PO3",), [region], tmp_path)


def test_recoverable_region_is_sound_on_a_small_grid(tmp_path) -> None:
    res = recoverable_region(LEADER, gaps=4, rel_speeds=3, steps=16, out_dir=tmp_path, progress=False)
    assert res["unsound_points"] == 0 and res["computed_recoverable"] > 0
    assert (tmp_path / "recoverable_leader.png").exists()


def test_region_validation() -> None:
    with pytest.raises(InvalidInputError, match="kind"):
        Region(kind="sideways")
    with pytest.raises(InvalidInputError, match="gap_m"):
        Region(gap_m=(10.0, 5.0, 3))
    with pytest.raises(Exception, match="unknown keys"):
        Region.from_dict({"gaps": [0, 1, 2]})


def test_cell_world_set_is_centred_where_a_speed_bound_is_clipped() -> None:
    """Leader speeds v_ego - rel clipped at 0: the nominal must be the box centre, or
    'nominal +- half-width' (how the spec reads a world set) would not cover the box."""
    region = Region(kind="leader", gap_m=(10.0, 20.0, 1), rel_speed_mps=(15.0, 25.0, 1))
    ws = region.cells()[0].world_set(region)
    o, box = ws.nominal.others[0], ws.other_sets[0]
    assert box.lower[3] == 0.0
    assert o.speed_mps == pytest.approx(float(box.center[3])) and o.x_m == pytest.approx(float(box.center[0]))
    assert ws.nominal.ego.speed_mps == pytest.approx(float(ws.ego_set.center[3]))


def _verify_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "simplex_drive.cli", "verify", *args], capture_output=True, text=True,
                          timeout=600)


def test_a_crashing_controller_is_an_error_not_open(tmp_path) -> None:
    """A controller that answers the wrong type: caught on load when a plain world shows it (one
    line, exit 2); otherwise every cell where it crashes is an error (not open), the report
    names the first message, and the command line exits 3 (distinct from falsified, 1)."""
    region = Region(kind="leader", gap_m=(0.0, 20.0, 1), rel_speed_mps=(0.0, 5.0, 1))
    with pytest.raises(InvalidInputError, match="must return .accel_mps2, steering_rad."):
        verify({"kind": "import", "path": "tests.proofs.planted:Broken"}, ("PO3",), [region], tmp_path)
    cli = _verify_cli("--controller", "tests.proofs.planted:Broken", "--obligation", "PO3",
                      "--out", str(tmp_path / "cli0"))
    err = cli.stderr
    assert cli.returncode == 2 and len(err.strip().splitlines()) == 1 and "command(world)" in err, err
    rep = verify({"kind": "import", "path": "tests.proofs.planted:BrokenWhenClose"}, ("PO3",), [region], tmp_path,
                 guarded=False, samples=1, progress=False)
    r = rep["results"]["PO3"]
    assert r["error"] == r["cells"] == 1 and r["open"] == 0 and not r["holds"]
    assert "TypeError" in r["first_error"] and "ERROR" in (tmp_path / "report.md").read_text()
    (tmp_path / "region.json").write_text(json.dumps([region.to_dict()]))
    cli = _verify_cli("--controller", "tests.proofs.planted:BrokenWhenClose", "--obligation", "PO3", "--guard", "none",
                      "--samples", "1", "--region", str(tmp_path / "region.json"), "--out", str(tmp_path / "cli"))
    assert cli.returncode == 3, (cli.returncode, cli.stderr[-800:])
    assert "ERROR" in cli.stderr
