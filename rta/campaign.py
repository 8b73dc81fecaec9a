"""The campaign's old home, kept so existing imports work: :mod:`rta.eval.campaign` (running,
resuming, stamping), :mod:`rta.eval.report` (the report) and :mod:`rta.highway.scenarios`
(the named scenarios). Nothing in the package imports this module."""

from __future__ import annotations

from rta.eval.campaign import DUMMY_ROWS, PAPER_TABLE1, ROWS, _key, _run_job, load_records, run_table1
from rta.eval.report import write_report
from rta.highway.scenarios import scenario_overrides

__all__ = ["ROWS", "DUMMY_ROWS", "PAPER_TABLE1", "run_table1", "write_report", "load_records", "scenario_overrides"]
_COMPAT = (_key, _run_job)
