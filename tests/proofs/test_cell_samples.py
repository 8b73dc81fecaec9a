"""``simplex-drive verify`` samples every PROVEN cell of PO3 and PO4 in highway-env
(proofs/cell_samples.py): the counts reach the report, and a planted failure in a proven cell
is a typed error naming the cell, with a trace ``simplex-drive replay`` loads and reproduces."""

from __future__ import annotations

import json

import pytest

from proofs.cell_samples import ACThenBackup, ProvenCellFalsifiedError, sample_cell, then_backup_spec
from proofs.cells import Region
from proofs.verify import _proven_samples, verify
from reach import Interval
from reach.errors import InvalidInputError, SimplexDriveError
from rta.registry import controller_from_spec
from rta.trace import Trace

# two PO4 cells of the default leader grid (its cells (11, 7) and (11, 8)) that PO3 and PO4 prove
TWO_CELLS = Region(kind="leader", gap_m=(55.0, 60.0, 1), rel_speed_mps=(7.5, 12.5, 2))


class LyingThrottle:
    """A planted AC: full throttle, while its ``command_set`` claims full braking — PO4 proves
    its cells from the claimed bound, the real command drives into the leader."""

    name = "lying-throttle"
    command_set_ignores_world = True

    def command(self, world):
        return (5.0, 0.0)

    def command_set(self, world_set):
        return Interval([-5.0, 0.0], [-5.0, 0.0])


LYING = {"kind": "import", "path": "tests.proofs.test_cell_samples:LyingThrottle"}
# a slow ego 12-16 m behind a (nearly) standing leader: braking saves it, full throttle for
# one period does not
STANDING_LEADER = Region(kind="leader", gap_m=(12.0, 16.0, 1), rel_speed_mps=(9.5, 10.0, 1), ego_speed_mps=10.0)


def test_verify_samples_every_proven_cell_and_reports_the_counts(tmp_path):
    rep = verify("orca-drive", ("PO3", "PO4"), [TWO_CELLS], tmp_path, samples=0, proven_samples=0,
                 po3_sample_steps=4, progress=False)
    for po in ("PO3", "PO4"):
        mine = [c for c in rep["cells"] if c["obligation"] == po]
        assert [c["status"] for c in mine] == ["proven", "proven"], po
        for c in mine:
            # corners and centre (5 points), each under the 5 behaviours of a leader
            assert c["samples"]["points"] == 5
            assert c["samples"]["samples"] == c["samples"]["passed"] == 25 - c["samples"]["skipped"] > 0
            assert set(c["samples"]["by_behaviour"]) == {"brake-now", "brake-delayed", "accelerate-to-cap",
                                                         "queue-stop", "lane-change"}
        ps = rep["results"][po]["proven_samples"]
        assert ps["enabled"] and ps["cells_sampled"] == 2 and ps["failed_cells"] == 0
        assert ps["samples"] == ps["passed"] == sum(c["samples"]["passed"] for c in mine)
    on_disk = json.loads((tmp_path / "report.json").read_text())
    assert on_disk["results"]["PO4"]["proven_samples"]["passed_per_cell_by_region"] == {"leader": {"25/25": 2}}
    assert on_disk["proven_cell_failures"] == []
    md = (tmp_path / "report.md").read_text()
    assert "proven cells sampled in highway-env" in md and "leader: 2 cells 25/25" in md


def test_sampling_is_configurable_and_can_be_switched_off(tmp_path, monkeypatch):
    monkeypatch.setenv("SIMPLEX_DRIVE_PROVEN_SAMPLES", "3")
    assert _proven_samples(None) == 3
    assert _proven_samples(0) == 0 and _proven_samples(-1) is None
    monkeypatch.setenv("SIMPLEX_DRIVE_PROVEN_SAMPLES", "off")
    assert _proven_samples(None) is None
    monkeypatch.setenv("SIMPLEX_DRIVE_PROVEN_SAMPLES", "many")
    with pytest.raises(InvalidInputError, match="SIMPLEX_DRIVE_PROVEN_SAMPLES"):
        _proven_samples(None)
    rep = verify("orca-drive", ("PO4",), [TWO_CELLS], tmp_path, samples=0, proven_samples=-1, progress=False)
    assert rep["results"]["PO4"]["proven"] == 2
    assert rep["results"]["PO4"]["proven_samples"] == {"enabled": False}
    assert all("samples" not in c for c in rep["cells"])


def test_the_po4_loop_is_the_ac_for_k_periods_then_the_backup():
    spec = then_backup_spec(LYING, 2)
    ctrl = controller_from_spec(spec)
    assert isinstance(ctrl, ACThenBackup) and ctrl.k == 2
    from proofs.cells import Cell

    w = Cell(0, 0, (20.0, 20.0), (0.0, 0.0)).world(STANDING_LEADER, 20.0, 0.0)
    assert [ctrl.command(w)[0] for _ in range(4)] == [5.0, 5.0, -5.0, -5.0]
    assert controller_from_spec(spec).calls == 0  # a fresh loop per run


def test_a_planted_failure_in_a_proven_cell_is_a_typed_error_with_a_replayable_trace(tmp_path, capsys):
    with pytest.raises(ProvenCellFalsifiedError) as err:
        verify(LYING, ("PO4",), [STANDING_LEADER], tmp_path, samples=0, proven_samples=0, progress=False)
    exc = err.value
    assert isinstance(exc, SimplexDriveError)
    msg = str(exc)
    assert "PO4 leader cell (0, 0) gap [12.0, 16.0] m, rel. speed [9.5, 10.0] m/s" in msg and "collision" in msg
    (f,) = exc.failures
    trace_file = tmp_path / "traces" / "PO4_leader_0_0_sample.json"
    assert f["trace_file"] == str(trace_file) and str(trace_file) in msg
    # the report was written first, the cell an error there (never a quiet "proven")
    rep = json.loads((tmp_path / "report.json").read_text())
    (cell,) = [c for c in rep["cells"] if c["obligation"] == "PO4"]
    assert cell["status"] == "error" and "SAMPLE FAILED" in cell["detail"]
    assert cell["sample_trace_file"] == "traces/PO4_leader_0_0_sample.json"
    assert rep["results"]["PO4"]["proven"] == 0 and rep["results"]["PO4"]["error"] == 1
    assert "PROVEN cells that FAILED" in (tmp_path / "report.md").read_text()
    # the trace loads and `simplex-drive replay` reproduces the collision
    tr = Trace.from_json(trace_file.read_text())
    assert tr.role == "alone" and tr.obligation.startswith("PO4 proven-cell sample")
    from simplex_drive.cli import main

    capsys.readouterr()
    assert main(["replay", str(trace_file)]) == 1
    assert "collision with vehicle 0 (ego responsible)" in capsys.readouterr().out


def test_the_cli_exits_non_zero_on_a_failed_proven_cell(tmp_path, capsys):
    from simplex_drive.cli import main

    reg = tmp_path / "region.json"
    reg.write_text(json.dumps(STANDING_LEADER.to_dict()))
    rc = main(["verify", "--controller", LYING["path"], "--obligation", "PO4", "--region", str(reg),
               "--samples", "0", "--proven-samples", "0", "--out", str(tmp_path / "out")])
    assert rc == 4  # a proof the simulator contradicts: its own exit code
    assert "PO4 leader cell (0, 0)" in capsys.readouterr().err


def test_the_honest_controller_passes_the_cell_the_liar_fails():
    """The planted cell is no trap for any controller: the same cell driven by braking passes."""
    brake = {"kind": "constant", "accel": -5.0, "steering": 0.0}
    from proofs.cells import Cell

    cell = Cell(0, 0, (12.0, 16.0), (9.5, 10.0))
    ok = sample_cell("PO4", cell, STANDING_LEADER, brake, n_random=0)
    assert ok["failure"] is None and ok["passed"] == ok["samples"] > 0
    bad = sample_cell("PO4", cell, STANDING_LEADER, LYING, n_random=0)
    assert bad["failure"] is not None and "collision" in bad["failure"]["violation"]
