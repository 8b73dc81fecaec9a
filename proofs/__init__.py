"""proofs: Theorem 1 of the paper and its proof obligations, checked by code (not built yet)."""

__all__: list[str] = []
