"""rta: controllers, safety spec, mode manager, runtime monitor and highway-env adapter.

Only :mod:`rta.cli` exists so far (the console script); the rest is built on ``reach``
by the issues that follow it.
"""

__all__: list[str] = []
