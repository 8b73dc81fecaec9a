"""proofs: Theorem 1 of the paper (z3) and its proof obligations PO1-PO4, checked by code, with
certificates or replayable counterexamples; offline verification and recoverable regions."""

__all__: list[str] = []
