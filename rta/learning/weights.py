"""Loading checkpoints as weights only: a ``state_dict`` read with ``torch.load(weights_only=True)``
(no pickled code is ever executed)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from reach.errors import InvalidInputError

__all__ = ["load_state_dict"]


def load_state_dict(path: str | Path, where: str) -> tuple[dict[str, Any], Path]:
    """The ``state_dict`` in ``path`` (a file, or a checkpoint folder holding ``policy.pt``)
    and the file it came from; ``where`` names the caller in the error."""
    import torch

    p = Path(path)
    if p.is_dir():
        p = p / "policy.pt"
    if not p.exists():
        raise InvalidInputError(f"{where}: expected a weights file, got {str(p)!r} (missing)")
    try:
        state = torch.load(p, weights_only=True, map_location="cpu")
    except Exception as exc:  # not a weights-only file (pickled code is refused), or corrupt
        raise InvalidInputError(
            f"{where}: {str(p)!r} is not a weights-only state_dict: {type(exc).__name__}: {exc}"
        ) from None
    return state, p
