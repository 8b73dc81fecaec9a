"""The safety specification (phi_safe) and the declared assumptions about other vehicles."""

from rta.spec.assumptions import Assumptions
from rta.spec.safety import SafetySpec, Verdict, Violation

__all__ = ["Assumptions", "SafetySpec", "Verdict", "Violation"]
