"""The ``simplex-drive`` command line: above the three packages (``reach`` ← ``rta`` ← ``proofs``),
dispatching to each package's commands and importing them lazily, so that nothing below it
imports it."""
