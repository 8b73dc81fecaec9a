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
