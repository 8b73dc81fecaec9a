"""Malformed input files: every loader validates against its JSON Schema (rta.schemas), so a
corrupted trace, counterexample or region file is one line on stderr and exit status 2 from
the command line, never a traceback (hypothesis feeds the corruptions)."""

from __future__ import annotations

import contextlib
import io
import json
import string

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rta.schemas import SCHEMAS, validate
from simplex_drive.cli import main

TRACE = {
    "kind": "trace",
    "role": "ac",
    "controller": {"kind": "constant", "accel": 0.5, "steering": 0.0},
    "density": 1.5,
    "seed": 3,
    "disturbance": {},
    "horizon_periods": 1,
    "steps": 4,
}
OLD_TRACE = {
    "kind": "simplex-trace",
    "density": 1.5,
    "seed": 3,
    "advanced": {"kind": "constant", "accel": 0.5, "steering": 0.0},
    "disturbance": {},
    "horizon_periods": 1,
    "decisions": 4,
}
CTRACE = {
    "kind": "controller-trace",
    "world": {"ego": {"x_m": 200.0, "y_m": 4.0, "heading_rad": 0.0, "speed_mps": 20.0}, "others": []},
    "controller": {"kind": "orca-drive"},
    "guarded": True,
    "disturbance": {},
    "steps": 4,
    "obligation": "PO3",
}
REGION = {"kind": "leader", "gap_m": [0.0, 60.0, 6], "rel_speed_mps": [-5.0, 10.0, 3], "ego_speed_mps": 15.0}
REQUIRED = {"trace": ["kind", "controller"], "simplex-trace": ["kind", "density", "seed", "advanced"],
            "controller-trace": ["kind", "world", "controller"]}
WRONG = {  # a value of the wrong type (or range) for each key the schema constrains
    "density": "fast",
    "seed": -1,
    "advanced": [1, 2],
    "role": "co-pilot",
    "first_command": [1.0],
    "disturbance": {"bogus": 1},
    "horizon_periods": 0,
    "decisions": "many",
    "world": {"others": []},
    "controller": {"kind": "teleport"},
    "guarded": "yes",
    "steps": 0,
    "kind": "something-else",
    "gap_m": [0.0, 60.0],
    "rel_speed_mps": "fast",
    "ego_speed_mps": -3.0,
    "lane": 1.5,
    "ego_offset_m": [1.0],
}


@st.composite
def corrupted(draw):
    name, base = draw(st.sampled_from([("trace", TRACE), ("simplex-trace", OLD_TRACE), ("controller-trace", CTRACE),
                                       ("region", REGION)]))
    how = draw(st.sampled_from(["drop", "wrong", "unknown", "truncate", "garbage"]))
    d = json.loads(json.dumps(base))
    if how == "drop" and name in REQUIRED:
        del d[draw(st.sampled_from(REQUIRED[name]))]
    elif how in ("drop", "wrong"):
        key = draw(st.sampled_from(sorted(k for k in d if k in WRONG)))
        d[key] = WRONG[key]
    elif how == "unknown":
        d[
            draw(
                st.text(string.ascii_lowercase, min_size=3, max_size=8).filter(
                    lambda k: k not in SCHEMAS[name]["properties"]
                )
            )
        ] = 1
    text = json.dumps(d)
    if how == "truncate":
        text = text[: draw(st.integers(1, len(text) - 2))]
    elif how == "garbage":
        text = draw(st.binary(min_size=1, max_size=40)).decode("latin-1")
    return name, text


def _run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    return rc, err.getvalue()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(corrupted())
def test_a_corrupted_file_is_one_line_and_exit_2(tmp_path, case) -> None:
    name, text = case
    f = tmp_path / f"{name}.json"
    f.write_text(text, encoding="latin-1")
    if name == "region":
        rc, err = _run(["verify", "--controller", "orca-drive", "--obligation", "PO3", "--region", str(f), "--out",
                        str(tmp_path / "v")])
    else:
        rc, err = _run(["replay", str(f)])
    assert rc == 2, (rc, err, text[:200])
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err and lines[0].startswith("simplex-drive "), err


def test_the_valid_files_pass_and_the_schemas_are_written(tmp_path) -> None:
    validate(TRACE, "trace", "t")
    validate(OLD_TRACE, "simplex-trace", "t")
    validate(CTRACE, "controller-trace", "t")
    validate(REGION, "region", "t")
    from rta.schemas import write

    for p in write(tmp_path):
        assert json.loads(p.read_text())["$schema"].startswith("https://json-schema.org/")
