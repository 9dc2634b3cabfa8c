"""occnav.parallel: every task gets its result in task order whatever the worker count, a worker
that dies is replaced and its task run again, and a task that keeps killing its worker fails
alone. The task functions are top-level: spawned workers import them from this module."""
from __future__ import annotations

import os

import pytest

from occnav import parallel

_OFFSET = 0   # set by `_set_offset` in every worker: shows the initializer ran there


def _set_offset(offset: int) -> None:
    global _OFFSET
    _OFFSET = offset


def _square(x: int) -> int:
    parallel.report(x)
    if x == 3:
        raise ValueError("three")
    return x * x + _OFFSET


def _dies_once(job: tuple[str, int]) -> int:
    marker, x = job
    if x == 2 and not os.path.exists(marker):   # the first try only: a transient crash
        open(marker, "w").close()
        os._exit(3)
    return x * x


def _always_dies(x: int) -> int:
    if x == 1:
        os._exit(3)
    return x * x


@pytest.mark.parametrize("workers", [0, 1, 2])
def test_results_are_complete_and_in_task_order(workers):
    tasks = list(range(6))
    seen, progress = [], []
    results = parallel.run(_square, tasks, workers, initializer=_set_offset, initargs=(100,),
                           on_result=lambda i, r: seen.append(i), on_progress=progress.append)
    assert [r for i, r in enumerate(results) if i != 3] == [x * x + 100 for x in tasks if x != 3]
    failed = results[3]
    assert isinstance(failed, parallel.Failed) and isinstance(failed.error, ValueError) and failed.deaths == 0
    assert sorted(seen) == tasks and sorted(progress) == tasks   # each once, none lost
    if workers == 0:
        assert seen == tasks and progress == tasks                # here: strictly in order


def test_a_worker_that_dies_once_is_replaced_and_its_task_run_again(tmp_path):
    marker = str(tmp_path / "died")
    results = parallel.run(_dies_once, [(marker, x) for x in range(4)], 2)
    assert results == [0, 1, 4, 9] and os.path.exists(marker)


def test_a_task_that_always_kills_its_worker_fails_after_the_limit_and_the_rest_finish():
    seen = []
    results = parallel.run(_always_dies, list(range(4)), 2, on_result=lambda i, r: seen.append(i))
    assert results == [0, parallel.Failed(deaths=parallel.MAX_DEATHS), 4, 9]
    assert sorted(seen) == [0, 1, 2, 3]


def _sleeps(job: tuple[str, int]) -> int:
    folder, x = job
    open(os.path.join(folder, f"{os.getpid()}.pid"), "w").close()
    import time

    time.sleep(120)
    return x


def test_a_terminated_run_stops_its_workers(tmp_path):
    """SIGTERM to the caller (kill, a job scheduler) must not leave workers running their task."""
    import signal
    import subprocess
    import sys
    import time

    code = ("import sys; sys.path.insert(0, sys.argv[1]); import test_parallel as t; "
            "from occnav import parallel; parallel.run(t._sleeps, [(sys.argv[2], i) for i in range(2)], 2)")
    proc = subprocess.Popen([sys.executable, "-c", code, os.path.dirname(__file__), str(tmp_path)])
    deadline = time.monotonic() + 60
    while len(list(tmp_path.glob("*.pid"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    pids = [int(f.stem) for f in tmp_path.glob("*.pid")]
    assert len(pids) == 2, "the workers never started"
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) != 0
    deadline = time.monotonic() + 15
    alive = pids
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [p for p in pids if _alive(p)]
    assert not alive, f"workers {alive} outlived the terminated run"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by its dead parent's successor) is not running
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False
