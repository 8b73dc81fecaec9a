"""The one registry: names read into typed specs and back, and every command's resolver taking
the same names."""

from __future__ import annotations

import pytest

from reach.errors import InvalidInputError
from rta.registry import (
    ADVANCED,
    HEADLINE_AC,
    NAMES,
    ControllerSpec,
    SimplexSpec,
    build,
    controller_from_spec,
    controller_spec,
    make,
    parse,
    spec_from_name,
)

SIMPLEX_NAMES = [f"simplex/{ac}" for ac in ADVANCED] + [
    "simplex/ppo-shield+filter", "simplex/ppo-shield+bcfilter", "simplex/ppo-shield+filter+bcfilter/k1",
    "simplex/ppo+filter/k4", "simplex/dummy-slow/k2/poff", "simplex/rta.controllers.orca_drive:OrcaDrive",
    "simplex/ppo/p4",
]
PLAIN_NAMES = [*NAMES, "rta.controllers.avo:Avo", 'spec:{"kind":"constant","accel":1.0,"steering":0.0}']


@pytest.mark.parametrize("name", PLAIN_NAMES + SIMPLEX_NAMES)
def test_every_name_round_trips_through_its_spec(name: str) -> None:
    spec = parse(name)
    assert parse(spec.name) == spec  # the canonical name reads back to the same value
    assert parse(spec.name).name == spec.name
    if isinstance(spec, SimplexSpec):
        assert parse(spec.key) == spec
    else:
        assert ControllerSpec.from_dict(spec.to_dict()) == spec
    hash(spec)  # a frozen value


def test_canonical_names_and_the_old_spellings() -> None:
    assert parse("simplex/ppo-shield+filter+bcfilter/k1").name == "simplex/ppo-shield+filter+bcfilter"
    assert parse("simplex/ppo-shield+bcfilter+filter") == parse("simplex/ppo-shield+filter+bcfilter")
    assert parse("simplex/ppo+switch") == parse("simplex/ppo")
    assert parse("simplex/ppo-shield").key == "simplex/ppo-shield/k1"  # what campaigns record
    assert parse("simplex/ppo", horizon_periods=4).key == "simplex/ppo/k4"
    assert parse("simplex/ppo/k2", horizon_periods=4).horizon_periods == 2  # the name's /k wins
    assert parse("rta.controllers.avo:Avo").name == "avo"  # the table's entry, by value
    assert parse("simplex/ppo", intervention="filter").name == "simplex/ppo+filter"
    for bad in ("nope", "simplex/orca-drive", "simplex/ppo+teleport", "simplex/ppo+filter+switch", "simplex/",
                "spec:{not json", "spec:{\"kind\": \"teleport\"}"):
        with pytest.raises(InvalidInputError):
            parse(bad)
    with pytest.raises(InvalidInputError, match="make_controller"):  # campaigns read this prefix as 'not built'
        make("not-a-controller")
    with pytest.raises(InvalidInputError, match="intervention"):
        parse("orca-drive", intervention="filter")


def test_the_headline_configuration_is_the_campaigns_one() -> None:
    """``simplex/ppo-shield`` (Table I's headline) builds the monitor as every campaign ran it:
    k = 1, switching, the progress rule after 2 periods, no BC filter — passed explicitly, not
    taken from RuntimeMonitor's own defaults (k = 4 there)."""
    spec = parse("simplex/ppo-shield")
    assert spec == SimplexSpec(NAMES[HEADLINE_AC], 1, "switch", False, 2)
    mon = make("simplex/ppo-shield").monitor
    assert (mon.k, mon.intervention, mon.bc_filter, mon.progress_periods) == (1, "switch", False, 2)
    mon = make("simplex/ppo-shield+filter+bcfilter/k1").monitor
    assert (mon.k, mon.intervention, mon.bc_filter, mon.progress_periods) == (1, "filter", True, 2)
    assert make("simplex/dummy-slow/k4/poff").monitor.progress_periods is None
    assert make("simplex/dummy-slow", horizon_periods=4).monitor.k == 4


def test_every_plain_name_resolves_in_every_command() -> None:
    """evaluate, table1, render and snapshot read names with :func:`parse`; verify and
    recoverable-region with ``controller_spec_from_name``; replay and the testing strategies
    with spec dicts (``controller_from_spec``): every built-in name passes each."""
    from proofs.verify import controller_spec_from_name
    from rta.schemas import validate

    not_traceable = []
    for name in PLAIN_NAMES:
        spec = parse(name)
        d = controller_spec_from_name(name)
        assert d == spec_from_name(name) == spec.to_dict()
        assert ControllerSpec.from_dict(d) == spec
        try:  # what replay reads: the controller inside a trace
            validate({"kind": "trace", "role": "ac", "controller": d, "density": 1.5, "seed": 0}, "trace", "t")
        except InvalidInputError:
            not_traceable.append(name)
    # IDM/MOBIL drives the ego inside highway-env: it has no trace form (the schema's kinds lack it)
    assert not_traceable == ["idm-mobil"]


def test_verify_takes_the_headline_ac() -> None:
    from proofs.verify import controller_spec_from_name
    from rta.learning.controller import SHIELD_WEIGHTS

    d = controller_spec_from_name("ppo-shield")
    assert d == {"kind": "ppo", "name": "ppo-shield"}
    ctrl = controller_from_spec(d)
    assert str(ctrl.weights_path) == str(SHIELD_WEIGHTS) and ctrl.name == "ppo-shield"
    assert controller_spec(ctrl) == d  # the inverse names the shipped policy, not its absolute path
    with pytest.raises(InvalidInputError, match="not the monitor"):
        controller_spec_from_name("simplex/ppo-shield")


def test_the_command_line_defaults_drive_the_headline_ac() -> None:
    from simplex_drive.cli import _controller_name, build_parser

    ap = build_parser()
    for cmd in (["evaluate", "--controller", "simplex"], ["render"], ["snapshot"]):
        args = ap.parse_args(cmd)
        assert args.advanced == HEADLINE_AC, cmd
    assert _controller_name(ap.parse_args(["evaluate", "--controller", "simplex"])) == "simplex/ppo-shield"
    assert ap.parse_args(["evaluate"]).horizon == ap.parse_args(["table1"]).horizon == 1 == parse(
        "simplex/ppo").horizon_periods


def test_the_old_tables_are_views_of_the_one() -> None:
    from rta.evaluation import CONTROLLERS

    assert set(CONTROLLERS) == set(NAMES)
    assert type(CONTROLLERS["dummy-slow"]()) is type(build(NAMES["dummy-slow"]))
    assert CONTROLLERS["dummy-slow"]() == make("dummy-slow")


def test_the_command_line_resolvers_refuse_and_take_the_same_names(tmp_path, capsys) -> None:
    import json

    from simplex_drive.cli import main

    for argv in (["evaluate", "--controller", "nope"], ["evaluate", "--controller", "simplex", "--advanced", "nope"],
                 ["table1", "--rows", "orca-drive,nope"], ["render", "--controller", "nope", "--out", "x.gif"],
                 ["verify", "--controller", "nope"], ["verify", "--controller", "simplex/ppo-shield"]):
        assert main(argv) == 2, argv
        assert "expected" in capsys.readouterr().err
    region = tmp_path / "region.json"
    region.write_text(json.dumps({"kind": "leader", "gap_m": [20.0, 40.0, 1], "rel_speed_mps": [0.0, 5.0, 1]}))
    out = tmp_path / "v"
    code = main(["verify", "--controller", "ppo-shield", "--obligation", "PO4", "--region", str(region), "--samples",
                 "0", "--proven-samples", "-1", "--out", str(out)])
    assert code in (0, 1)  # the headline AC is verified, not refused (its cells proven, open or falsified)
    rep = json.loads((out / "report.json").read_text())
    assert rep["controller"] == {"kind": "ppo", "name": "ppo-shield"} and rep["results"]["PO4"]["error"] == 0
