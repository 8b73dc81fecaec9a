"""The monitor as a controller (:class:`SimplexController`, what ``simplex/<ac>`` names build),
and the defaults of the Simplex configuration every command shares.

The defaults are those every Table I campaign ran with: k = :data:`HORIZON_PERIODS` (Table I's
horizon; the shield's and the command line's default too), the paper's switching, the progress
rule after :data:`PROGRESS_PERIODS` stalled periods. They are passed to
:class:`~rta.monitor.RuntimeMonitor` explicitly, so a change of the monitor's own keyword
defaults (k = 4 in its signature) changes no named configuration.
"""

from __future__ import annotations

from typing import Any

from rta.monitor import INTERVENTIONS
from rta.world import WorldState

__all__ = ["SimplexController", "HORIZON_PERIODS", "PROGRESS_PERIODS", "INTERVENTIONS"]

#: k of Eq. (1) in every named configuration without ``/k<K>`` (Table I's)
HORIZON_PERIODS = 1
#: the progress rule's stalled periods in every named configuration (what the campaigns ran;
#: ``SimplexShield``'s own default is 4, the training configuration of ``ppo-shield``)
PROGRESS_PERIODS = 2


class SimplexController:
    """The monitor as a controller (for ``run_episode``): ORCA-Drive the BC, ``advanced`` the
    AC; counts modes and switches (:meth:`summary`)."""

    def __init__(self, advanced: Any, horizon_periods: int = HORIZON_PERIODS, intervention: str = "switch",
                 bc_filter: bool = False, progress_periods: int | None = PROGRESS_PERIODS) -> None:
        from rta.controllers import OrcaDrive
        from rta.monitor import RuntimeMonitor

        self.name = (
            f"simplex/{getattr(advanced, 'name', 'ac')}"
            + ("" if intervention == "switch" else f"+{intervention}")
            + ("+bcfilter" if bc_filter else "")
        )
        self.monitor = RuntimeMonitor(advanced, OrcaDrive(), horizon_periods=horizon_periods, intervention=intervention,
                                      bc_filter=bc_filter, progress_periods=progress_periods)
        self.modes: list[str] = []

    def reset(self) -> None:
        self.monitor.reset()
        self.modes = []

    def decide(self, world: WorldState) -> Any:
        d = self.monitor.decide(world)
        self.modes.append(d.mode.value)
        return d

    def summary(self) -> dict[str, Any]:
        n = len(self.modes)
        sw = sum(1 for a, b in zip(self.modes[:-1], self.modes[1:], strict=True) if a != b)
        return {"bc_active_ratio": (self.modes.count("BC") / n) if n else None, "switches": sw}
