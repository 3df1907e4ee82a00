"""Execution engines: run chunk tasks and hand back their results as they finish.

- ``inprocess``: this process, numba's threads spread over each batch (only the renderer runs
  in parallel: compositing, encoding and labels use one core);
- ``local`` with N workers: N spawned processes, one numba thread each (no oversubscription);
- ``ray``: Ray tasks on a local or remote cluster (``address``), the face assets shipped once
  through Ray's object store, so that nodes need no shared copy of the fits.

Every engine runs the same function (:func:`faceset.dataset.chunk.render_chunk`) on the same
chunks, so all write identical files. Only the driver writes to the output folder.
"""

from __future__ import annotations

import functools
import os
from collections import OrderedDict
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

from ..errors import FacesetError
from .asset import FaceAsset
from .chunk import ChunkResult, RenderSettings, render_chunk
from .views import View

ENGINES = ("local", "ray")
AUTO_PROCESS_CHUNKS = 8  # from 8 chunks (512 images) on, worker processes beat this process


@dataclass(frozen=True)
class Task:
    """One chunk of one identity, rendered from one of its fits (spec ``fits``)."""

    identity: str
    chunk: int
    views: tuple[tuple[int, View], ...]
    fit: int = 0

    @property
    def asset(self) -> str:
        """The key of its face asset in an engine's ``assets``."""
        return asset_key(self.identity, self.fit)


def asset_key(identity: str, fit: int) -> str:
    return identity if fit == 0 else f"{identity}#{fit}"


@functools.lru_cache(maxsize=8)
def _asset(path: str) -> FaceAsset:
    return FaceAsset.load(path)


def _render_task(asset_path: str, task: Task, settings: RenderSettings) -> ChunkResult:
    return render_chunk(_asset(asset_path), list(task.views), settings)


def _one_thread() -> None:
    import numba

    numba.set_num_threads(1)


def in_process(tasks, assets: dict[str, Path], settings) -> Iterator[tuple[Task, ChunkResult]]:
    for task in tasks:
        yield task, _render_task(str(assets[task.asset]), task, settings)


class WorkerDiedError(FacesetError):
    """A worker process ended without an answer (killed, or out of memory)."""


def _lost(task: Task, in_flight) -> WorkerDiedError:
    """The one-line error of a dead worker: the chunk whose result was lost and the others
    that were in flight (a dead worker breaks the whole pool)."""
    others = sorted(f"{t.identity} {t.chunk}" for t in in_flight if t != task)
    also = f" (also in flight, not written: chunks {', '.join(others)})" if others else ""
    return WorkerDiedError(
        f"a worker process died (killed, or out of memory) while rendering chunk {task.chunk} "
        f"of {task.identity}{also}; the chunks written are kept: run the same command again "
        "to render the rest"
    )


def local_processes(tasks, assets: dict[str, Path], settings, workers: int):
    """``workers`` spawned processes (spawn, not fork: numba's thread pool is not fork-safe).
    A worker that dies stops the run with :class:`WorkerDiedError` naming the lost chunks;
    the chunks already handed back stay written, so the run resumes from them."""
    tasks = list(tasks)
    with ProcessPoolExecutor(
        workers, mp_context=get_context("spawn"), initializer=_one_thread
    ) as pool:
        pending = {}
        queue = iter(tasks)
        try:
            for task in queue:
                pending[pool.submit(_render_task, str(assets[task.asset]), task, settings)] = task
                if len(pending) >= 2 * workers:
                    break
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    task = pending.pop(future)
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        raise _lost(task, pending.values()) from None
                    yield task, result
                    nxt = next(queue, None)
                    if nxt is not None:
                        pending[
                            pool.submit(_render_task, str(assets[nxt.asset]), nxt, settings)
                        ] = nxt
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def ray_tasks(tasks, assets: dict[str, Path], settings, address: str | None, workers: int):
    """Ray tasks (one CPU each); ``address`` None starts a local Ray with ``workers`` CPUs."""
    try:
        import ray
    except ImportError:
        raise FacesetError("--engine ray needs Ray: pip install 'faceset[cluster]'") from None
    started = not ray.is_initialized()
    if started:
        options = {"address": address} if address else {"num_cpus": workers}
        os.environ.setdefault("RAY_DISABLE_IMPORT_WARNING", "1")
        try:
            ray.init(include_dashboard=False, log_to_driver=False, **options)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise FacesetError(
                f"cannot start or reach Ray at {address or 'local'}: {str(exc).splitlines()[0]}"
            ) from None
    try:
        remote = ray.remote(num_cpus=1)(_render_remote)
        refs = {key: ray.put(FaceAsset.load(path)) for key, path in assets.items()}
        limit = 2 * max(1, int(ray.cluster_resources().get("CPU", workers)))
        pending, queue = {}, iter(list(tasks))
        for task in queue:
            pending[remote.remote(refs[task.asset], str(assets[task.asset]), task, settings)] = task
            if len(pending) >= limit:
                break
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            task = pending.pop(done[0])
            yield task, ray.get(done[0])
            nxt = next(queue, None)
            if nxt is not None:
                pending[remote.remote(refs[nxt.asset], str(assets[nxt.asset]), nxt, settings)] = nxt
    finally:
        if started:
            ray.shutdown()


_REMOTE_ASSETS: OrderedDict[str, FaceAsset] = OrderedDict()  # per Ray worker: path -> asset
REMOTE_ASSETS_KEPT = 8  # as many as chunk.coarse_mesh caches


def _render_remote(asset: FaceAsset, key: str, task: Task, settings: RenderSettings) -> ChunkResult:
    """A chunk on a Ray worker. Every task receives a fresh copy of the asset from the object
    store; the worker keeps the first one it saw under ``key`` (the last few used) and renders
    with that, so that what is cached per asset (the coarse mesh, chunk.coarse_mesh) is built
    once per worker, not once per chunk, and a long-lived worker does not hoard assets."""
    _one_thread()
    asset = _REMOTE_ASSETS.setdefault(key, asset)
    _REMOTE_ASSETS.move_to_end(key)
    while len(_REMOTE_ASSETS) > REMOTE_ASSETS_KEPT:
        _REMOTE_ASSETS.popitem(last=False)
    return render_chunk(asset, list(task.views), settings)


def auto_workers(engine: str, chunks: int) -> int:
    """The worker count when none is given: every CPU for Ray; for local processes every CPU
    once the run is long enough to repay their start-up (about a second each), else this
    process (whose renderer still spreads each batch over numba's threads)."""
    cpus = os.cpu_count() or 1
    if engine == "ray":
        return cpus
    return min(cpus, chunks) if chunks >= AUTO_PROCESS_CHUNKS else 1


def run(
    tasks,
    assets: dict[str, Path],
    settings: RenderSettings,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
):
    """Results (task, ChunkResult) in the order they finish; ``workers`` None: see
    :func:`auto_workers`."""
    if engine not in ENGINES:
        raise FacesetError(f"--engine must be one of {', '.join(ENGINES)}")
    tasks = list(tasks)
    if workers is None:
        workers = auto_workers(engine, len(tasks))
    if engine == "ray":
        return ray_tasks(tasks, assets, settings, address, workers)
    if workers == 1:
        return in_process(tasks, assets, settings)
    return local_processes(tasks, assets, settings, workers)
