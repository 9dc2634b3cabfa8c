"""One process pool for the benchmark and the dataset, that survives dead workers.

`run(fn, tasks, workers)` calls the top-level function `fn` on every task and returns the
results in task order, handing each to `on_result(i, result)` as soon as it is there (`i`, the
task's position in `tasks`, is its key for the run, so equal tasks may appear twice).
`workers=0` runs them in this process, in order (debugging, tests, and no start-up cost);
otherwise they run in `workers` spawned processes, each set up once by `initializer(*initargs)`:
spawn, not fork, so that no worker inherits the state of pybullet, torch or threads.

A worker process that dies (killed, out of memory, a segfault in native code) breaks the whole
pool: the pool is rebuilt and every task it lost runs again, so a death never costs the tasks
that were queued. The tasks that were running when a worker died are suspects: they run again
last, one worker at a time, so that a further death is theirs alone; a task whose worker died
`max_deaths` times gets `Failed(deaths=n)` instead of a result. A task that raises, or whose
result cannot come back from its worker (it does not pickle), gets `Failed(error=err)`. The
caller turns a `Failed` into its error row or message; `run` itself never gives up on the rest.

A task may call `report(item)` as it goes: `on_progress(item)` gets the item in this process.
Nothing here decides by the clock (a timeout only paces the progress), so a deterministic `fn`
gives the same results whatever the timing and the number of workers.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import shutil
import signal
import tempfile
import threading
from collections import Counter
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from queue import Empty
from typing import Any, Callable, Sequence

MAX_DEATHS = 2   # a task that killed its worker this often would only do it again
_POLL_S = 0.2   # how often progress is passed on while no task finishes (display only)


@dataclass(frozen=True)
class Failed:
    """No result: the task raised `error`, or its worker process died `deaths` times (error None)."""

    error: BaseException | None = None
    deaths: int = 0


def run(fn: Callable[[Any], Any], tasks: Sequence, workers: int = 0, *,
        on_result: Callable[[int, Any], None] | None = None, initializer: Callable | None = None,
        initargs: tuple = (), on_progress: Callable[[Any], None] | None = None,
        max_deaths: int = MAX_DEATHS) -> list:
    """`fn(task)` for every task (see the module doc); an exception from `on_result` or
    `on_progress` stops the run and propagates."""
    results: list = [None] * len(tasks)

    def done(i: int, result) -> None:
        results[i] = result
        if on_result is not None:
            on_result(i, result)

    if workers <= 0:
        _run_here(fn, tasks, done, initializer, initargs, on_progress)
        return results
    # a manager's queue, not a pipe: a worker killed while reporting holds no lock the others need
    with _sigterm_as_interrupt(), (mp.get_context("spawn").Manager() if on_progress else nullcontext()) as manager:
        queue = manager.Queue() if manager else None
        _run_pool(fn, tasks, workers, done, (initializer, initargs, queue), on_progress, max_deaths)
    return results


@contextmanager
def _sigterm_as_interrupt():
    """SIGTERM (`kill`, a job scheduler) ends the run the way Ctrl-C does, through the cleanup
    that stops the workers: by default it would end this process alone, and each orphaned
    worker would finish its task (minutes of CPU for a trial) before it noticed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


# ---- in the worker processes ------------------------------------------------------------
_MARKS: str | None = None          # where `_call` notes the task this worker is running
_REPORT: Callable | None = None


def report(item) -> None:
    """From inside a task: pass `item` to the caller's `on_progress` (dropped without one)."""
    if _REPORT is not None:
        _REPORT(item)


def _init(marks: str, queue, initializer, initargs) -> None:
    global _MARKS, _REPORT
    _MARKS, _REPORT = marks, (queue.put if queue is not None else None)
    if initializer is not None:
        initializer(*initargs)


def _call(fn, i: int, task):
    """fn(task), after noting `i` in MARKS/<pid>: when a worker dies, the notes tell the tasks it
    was running from those still queued. A file per worker, replaced atomically, needs no lock
    that a killed worker could leave held."""
    tmp = Path(_MARKS) / f"{os.getpid()}.tmp"
    tmp.write_text(str(i), encoding="utf-8")
    os.replace(tmp, tmp.with_suffix(""))
    return fn(task)


# ---- in this process --------------------------------------------------------------------
def _run_here(fn, tasks, done, initializer, initargs, on_progress) -> None:
    global _REPORT
    _REPORT = on_progress
    try:
        if initializer is not None:
            initializer(*initargs)
        for i, task in enumerate(tasks):
            try:
                result = fn(task)
            except Exception as err:  # as in a worker: the caller decides what a failure means
                result = Failed(error=err)
            done(i, result)
    finally:
        _REPORT = None


def _run_pool(fn, tasks, workers, done, init, on_progress, max_deaths) -> None:
    """Pool passes until every task has a result or has failed."""
    deaths: Counter = Counter()
    todo = list(range(len(tasks)))
    while todo:
        # suspects go last and alone, so that a second death is charged to the right task
        fresh = [i for i in todo if not deaths[i]]
        batch, n = (fresh, workers) if fresh else (todo, 1)
        todo = [i for i in todo if deaths[i]] if fresh else []
        lost, started = _pass(fn, tasks, batch, n, done, init, on_progress)
        # nothing had started (a worker died setting up): every lost task is charged, so this ends
        charged = started or set(lost)
        for i in lost:
            deaths[i] += i in charged
            if deaths[i] >= max_deaths:
                done(i, Failed(deaths=deaths[i]))
            else:
                todo.append(i)


def _pass(fn, tasks, batch, workers, done, init, on_progress) -> tuple[list[int], set[int]]:
    """One pool over the tasks `batch` names: hands on what comes back; returns the tasks lost
    to a dead worker, in task order, and those among them that had started."""
    initializer, initargs, queue = init
    marks = tempfile.mkdtemp(prefix="occnav-running-")
    ex = ProcessPoolExecutor(max_workers=min(workers, len(batch)), mp_context=mp.get_context("spawn"),
                             initializer=_init, initargs=(marks, queue, initializer, initargs))
    lost: list[int] = []
    try:
        pending = {}
        for k, i in enumerate(batch):
            try:
                pending[ex.submit(_call, fn, i, tasks[i])] = i
            except BrokenProcessPool:  # it broke while we were still submitting
                lost += batch[k:]
                break
        while pending:
            finished, _ = wait(pending, timeout=_POLL_S if queue else None, return_when=FIRST_COMPLETED)
            _drain(queue, on_progress)  # first, so that a task's progress comes before its result
            for fut in sorted(finished, key=pending.get):
                i = pending.pop(fut)
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    lost.append(i)
                    continue
                except Exception as err:  # it raised, or its result could not come back
                    result = Failed(error=err)
                done(i, result)
    except BaseException:
        _stop_workers(ex)
        ex.shutdown(wait=False, cancel_futures=True)
        shutil.rmtree(marks, ignore_errors=True)
        raise
    ex.shutdown(wait=True)
    _drain(queue, on_progress)
    running = {int(f.read_text(encoding="utf-8")) for f in Path(marks).iterdir() if f.suffix != ".tmp"}
    shutil.rmtree(marks, ignore_errors=True)
    return sorted(lost), running & set(lost)


def _stop_workers(ex: ProcessPoolExecutor) -> None:
    # shutdown() lets running tasks finish, and the executor has no public way to stop them
    # before Python 3.14 (terminate_workers): an interrupted run must not leave them running
    for proc in list((getattr(ex, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()


def _drain(queue, on_progress) -> None:
    while queue is not None:
        try:
            item = queue.get_nowait()
        except Empty:
            return
        on_progress(item)
