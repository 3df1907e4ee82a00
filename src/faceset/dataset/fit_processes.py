"""The fits of one photo spread over processes (``faceset make``'s spec ``fits``).

Once a photo is observed (its box and landmarks), its ``fits`` fits differ only in the
Differential Evolution seed, and each one's fit, texture and face asset is a function of that
seed and the observation alone. So with p processes the parent takes the jobs 0, p, 2p, ...
(fit 0 first: its progress is the one shown) and spawned helper i the jobs i, i + p, ...;
the files are those the jobs one after the other write, wherever each ran. While they run side
by side every process renders on one numba thread (p processes on p cores, none
oversubscribed; make's fit jobs multiply on one BLAS thread wherever they run, make.py); the
parent's thread count is restored afterwards.

A helper
- ignores Ctrl-C (a terminal sends it to the whole process group): the parent, interrupted or
  failing, ends every helper (SIGTERM) and waits for it before the error goes on;
- on SIGTERM raises SystemExit, so that a file being written is removed (atomic.py); a fit
  folder whose key is not yet written is fitted again by the next run (store.state);
- writes nothing to the terminal (its standard error is the null device: native libraries
  print there past the parent's one-line messages) and hands back each job's warnings, which
  the parent issues again (the command line prints them as its own), and the error a job
  raised, which the parent raises (a FacesetError stays a one-line error); a helper that dies
  without an answer (killed, out of memory) is a :class:`FitProcessDiedError`.
"""

from __future__ import annotations

import pickle
import signal
import traceback
import warnings
from collections.abc import Callable, Sequence
from multiprocessing import get_context

from ..errors import FacesetError

__all__ = ["FitProcessDiedError", "spread"]


class FitProcessDiedError(FacesetError):
    """A helper process ended without an answer (killed, or out of memory)."""


def _stop(signum, frame) -> None:
    raise SystemExit(128 + signum)


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling, else a RuntimeError with its traceback's text; an
    unexpected error carries the helper's traceback as a note."""
    text = "".join(traceback.format_exception(exc))
    if not isinstance(exc, FacesetError | OSError):
        exc.add_note(f"raised in a fit process:\n{text}")
    try:
        pickle.loads(pickle.dumps(exc))
    except Exception:
        return RuntimeError(f"a fit process failed:\n{text}")
    return exc


def _helper(conn) -> None:
    """A spawned helper's main: receive (work, jobs, shared) on ``conn``, then
    ``work(job, shared)`` for each job, answering ("done", warnings) or ("error", exception)
    after each. (The work comes over ``conn``, not as the process's arguments: the parent
    writes those while it still holds the pipe's other end, and would wait forever on a
    helper killed while reading them.)"""
    import os

    import numba

    # what native libraries print (MediaPipe's delegate INFO lines) would reach the user's
    # terminal past the parent's one-line messages: a helper's words go back over ``conn``
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 2)
    os.close(null)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop)
    numba.set_num_threads(1)
    try:
        work, jobs, shared = conn.recv()
        for job in jobs:
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("default")
                    shared = work(job, shared) or shared
            except Exception as exc:
                conn.send(("error", _portable(exc)))
                return
            conn.send(("done", [(str(w.message), w.category) for w in caught]))
    finally:
        conn.close()


def _died(job, describe: Callable) -> FitProcessDiedError:
    return FitProcessDiedError(
        f"the process fitting {describe(job)} died (killed, or out of memory); the fits "
        "written are kept: run the same command again to make the rest"
    )


def _answers(conn, jobs: Sequence, describe: Callable) -> None:
    """Wait for a helper's answer to each of ``jobs``: re-issue its warnings, raise its error."""
    for job in jobs:
        try:
            kind, payload = conn.recv()
        except (EOFError, OSError):
            raise _died(job, describe) from None
        if kind == "error":
            raise payload
        for message, category in payload:
            warnings.warn(message, category, stacklevel=2)


def spread(
    jobs: Sequence,
    processes: int,
    own: Callable,
    helper: Callable,
    shared=None,
    describe: Callable = str,
) -> None:
    """Run every job over ``processes`` processes (this one among them): ``own(job, shared)``
    here, ``helper(job, shared)`` (picklable: a module function or a partial of one) in the
    helpers, each process chaining the ``shared`` its jobs return (None: keep the last);
    ``shared`` (picklable) starts every chain. ``describe(job)`` names a job in an error."""
    import numba

    lanes = [list(jobs[i::processes]) for i in range(max(1, processes))]
    context = get_context("spawn")  # numba's thread pool is not fork-safe
    helpers = []
    threads = numba.get_num_threads()
    try:
        for lane in lanes[1:]:
            if not lane:
                continue
            mine, theirs = context.Pipe()
            process = context.Process(target=_helper, args=(theirs,), daemon=True)
            process.start()
            theirs.close()
            helpers.append((process, mine, lane))
            try:
                mine.send((helper, lane, shared))
            except OSError:  # it died before it read them
                raise _died(lane[0], describe) from None
        numba.set_num_threads(1)
        for job in lanes[0]:
            shared = own(job, shared) or shared
        for process, conn, lane in helpers:
            _answers(conn, lane, describe)
            process.join()
    finally:
        numba.set_num_threads(threads)
        for process, conn, _ in helpers:
            if process.is_alive():
                process.terminate()
            process.join()
            conn.close()
