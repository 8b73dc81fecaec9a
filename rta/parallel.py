"""Independent jobs on a process pool or on Ray — the one scale-out helper every campaign uses
(Table I episodes, verification cells, recoverable-region points, evaluations)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from reach.errors import InvalidInputError

__all__ = ["run_jobs"]


def run_jobs(fn: Callable[[Any], Any], jobs: Sequence[Any], *, workers: int = 1, backend: str = "local",
             ray_address: str | None = None) -> Iterator[tuple[int, Any]]:
    """Yield ``(index, fn(jobs[index]))`` as each job finishes (in any order).

    ``backend="local"``: in this process (``workers <= 1``) or on a ``ProcessPoolExecutor`` of
    ``workers``; ``backend="ray"``: as Ray tasks on ``ray.init(address=ray_address)`` (an
    already initialised Ray is used as it is). ``fn`` must be importable (a module-level
    function) for both pools."""
    if backend == "ray":
        try:
            import ray
        except ImportError:
            raise InvalidInputError(
                "backend 'ray' needs the optional dependency ray (pip install 'simplex-drive[ray]')"
            ) from None
        if not ray.is_initialized():
            ray.init(address=ray_address, include_dashboard=False, log_to_driver=False)
        task = ray.remote(fn)
        refs = {task.remote(j): i for i, j in enumerate(jobs)}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield refs[done[0]], ray.get(done[0])
        return
    if backend != "local":
        raise InvalidInputError(f"backend: expected 'local' or 'ray', got {backend!r}")
    if workers <= 1:
        for i, j in enumerate(jobs):
            yield i, fn(j)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=workers) as ex:
        futs = {ex.submit(fn, j): i for i, j in enumerate(jobs)}
        for f in as_completed(futs):
            yield futs[f], f.result()
