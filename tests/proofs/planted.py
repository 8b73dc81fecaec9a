"""A planted bad baseline controller for the PO3 tests: full throttle into the leader."""

from reach import Interval


class IntoLeader:
    name = "into-leader"
    command_set_ignores_world = True

    def command(self, world):
        return (5.0, 0.0)

    def command_set(self, world_set):
        return Interval([5.0, 0.0], [5.0, 0.0])


class Broken:
    """A controller whose ``command`` returns a bare float (a user's bug)."""

    name = "broken"

    def command(self, world):
        return 5.0


class BrokenWhenClose:
    """A controller that answers a bare float once a leader is within 30 m (a bug the load-time
    probe, with its leader 40 m ahead, does not see)."""

    name = "broken-when-close"

    def command(self, world):
        e = world.ego
        if any(0.0 < o.x_m - e.x_m < 30.0 and abs(o.y_m - e.y_m) < 2.0 for o in world.others):
            return 5.0
        return (0.0, 0.0)
