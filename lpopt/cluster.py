"""Running lpopt's independent tasks on a Dask cluster (``dask.distributed``).

Clause generation (one task per chunk of trajectories, :mod:`lpopt.coverage`) and the
table sweeps (one task per cell, :mod:`lpopt.tables`) run here when a scheduler is named:
``--scheduler ADDRESS`` (``tcp://host:8786``, or a scheduler file ``*.json``), the
environment variable :data:`SCHEDULER_ENV`, or ``local`` for a
``LocalCluster(processes=True)`` of ``--workers`` single-threaded processes started for the
run. Without one, lpopt uses its own process pool. The results do not depend on the engine.

Every task is submitted with a bounded number in flight (:func:`run_tasks`), so neither the
client nor the scheduler holds the inputs or results of all tasks at once. An interrupted
run (KeyboardInterrupt, SIGTERM turned into ``SystemExit``, any error) cancels every future
it submitted before the exception leaves: the scheduler forgets the tasks, and a
``LocalCluster`` started for the run is closed with its worker processes.

``distributed`` is imported only when a scheduler is used (it costs about 0.5 s).

lpopt's own process pool is here too (:func:`process_pool`, :func:`run_pool`): spawned
workers, each tied to its parent by :func:`worker_init` before it imports anything heavy
(this module imports nothing heavy), a bounded number of tasks in flight, and every worker
stopped when the run fails or is interrupted.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import logging
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from pathlib import Path

from ._isolate import isolate_multiprocessing
from .checks import check_workers
from .errors import InputError

__all__ = ["SCHEDULER_ENV", "LOCAL", "resolve_scheduler", "dask_client", "run_tasks",
           "worker_init", "set_parent_death_signal", "process_pool", "run_pool", "stop_pool"]

log = logging.getLogger(__name__)

#: Environment variable naming the Dask scheduler to use when ``--scheduler`` is not given.
SCHEDULER_ENV = "LPOPT_DASK_SCHEDULER"
#: The scheduler value that starts a LocalCluster for the run.
LOCAL = "local"


def _distributed():
    import distributed  # heavy optional engine: only runs that name a scheduler pay for it

    return distributed


def resolve_scheduler(scheduler: str | None) -> str | None:
    """The scheduler a run uses: ``scheduler``, else :data:`SCHEDULER_ENV`, else None.

    Returns None (lpopt's own process pool), :data:`LOCAL`, a scheduler address or the
    path of a scheduler file. An empty string means None. A scheduler file that does not
    exist (or is a folder) is an InputError at once: ``distributed`` would wait for it to
    appear.
    """
    value = scheduler if scheduler is not None else os.environ.get(SCHEDULER_ENV, "")
    value = (value or "").strip()
    if not value:
        return None
    if value.endswith(".json") and "://" not in value:
        env = f" (from {SCHEDULER_ENV})" if scheduler is None else ""
        if not Path(value).exists():
            raise InputError(f"scheduler file {value}: no such file{env}; start the scheduler "
                             f"with --scheduler-file {value}, or pass 'local'")
        if not Path(value).is_file():
            raise InputError(f"scheduler file {value}: is a folder, not a file{env}")
        return value
    if value == LOCAL or "://" in value or ":" in value:
        return value
    raise InputError(f"scheduler: must be 'local', a scheduler address such as "
                     f"tcp://host:8786 or a scheduler file *.json, got {value!r}"
                     + (f" (from {SCHEDULER_ENV})" if scheduler is None else ""))


@contextlib.contextmanager
def dask_client(scheduler: str, *, workers: int = 1) -> Iterator:
    """A ``distributed.Client`` on ``scheduler`` (see :func:`resolve_scheduler`).

    ``local`` starts a ``LocalCluster`` of ``workers`` processes with one thread each (no
    dashboard) and closes it, workers included, when the block ends however it ends. An
    address or scheduler file connects to a running cluster and only closes the client.
    """
    if scheduler == LOCAL:
        workers = check_workers(int(workers), "workers")
    distributed = _distributed()
    cluster = None
    isolate_multiprocessing()  # workers and nannies import nothing from the working folder
    try:
        if scheduler == LOCAL:
            cluster = distributed.LocalCluster(
                n_workers=int(workers), threads_per_worker=1, processes=True,
                # No dashboard. The scheduler's HTTP server (health and metrics routes)
                # starts anyway, and with dashboard_address=None it takes port 8787
                # (dask/distributed#8136), so two runs at once collide: ":0" takes a free port.
                dashboard_address=":0", scheduler_kwargs={"dashboard": False},
                # a task's error reaches the client as its exception; what the scheduler
                # and workers log besides (comms cut by an interrupt, heartbeats to a
                # scheduler that is going) would print tracebacks that are not results
                silence_logs=logging.CRITICAL)
            client = distributed.Client(cluster)
        elif scheduler.endswith(".json"):
            client = distributed.Client(scheduler_file=scheduler)
        else:
            client = distributed.Client(scheduler)
    except OSError as exc:
        if cluster is not None:
            cluster.close()
        raise InputError(f"scheduler {scheduler!r}: cannot connect ({exc})") from exc
    try:
        yield client
    finally:
        # the run's outcome is decided; what distributed logs while the cluster is torn down
        # (comms closing under an interrupt, with tracebacks) is noise, not a result
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        if sys.exc_info()[0] is not None:
            # interrupted (SIGTERM, Ctrl-C, an error): tasks of a scatter or a comm cut short
            # are reported by asyncio when they are collected, possibly after this block
            logging.getLogger("asyncio").setLevel(logging.CRITICAL)
        with contextlib.suppress(Exception):
            client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()


def run_tasks(client, fn: Callable, args: Iterable[tuple], on_result: Callable, *,
              window: int, ordered: bool = False) -> None:
    """Run ``fn(*a)`` for every ``a`` of ``args`` on ``client``, ``window`` at a time.

    ``on_result(i, result)`` is called in the calling thread as each task finishes (in
    submission order when ``ordered``), so results can be merged and dropped as they come.
    Tasks are submitted with ``pure=False`` (no hashing of their inputs) and at most
    ``window`` are in flight. On any exception, KeyboardInterrupt and SystemExit included,
    every submitted future is cancelled (``force=True``) before the exception propagates.
    """
    distributed = _distributed()
    it = iter(enumerate(args))
    pending: dict = {}  # future -> task index
    done: dict = {}  # finished out of order, waiting for their turn (ordered only)
    next_out = 0

    def submit_one() -> bool:
        try:
            i, a = next(it)
        except StopIteration:
            return False
        pending[client.submit(fn, *a, pure=False)] = i
        return True

    try:
        while len(pending) < max(1, window) and submit_one():
            pass
        ac = distributed.as_completed(list(pending))
        for fut in ac:
            i = pending.pop(fut)
            result = fut.result()
            fut.release()
            if ordered:
                done[i] = result
                while next_out in done:
                    on_result(next_out, done.pop(next_out))
                    next_out += 1
            else:
                on_result(i, result)
            if submit_one():
                ac.add(next(reversed(pending)))
    except BaseException:
        futures = list(pending)
        if futures:
            log.info("cancelling %d Dask task(s)", len(futures))
            with contextlib.suppress(Exception):
                client.cancel(futures, force=True)
        raise


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: cancel what is queued and terminate the running workers."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in procs:
        with contextlib.suppress(Exception):
            proc.join(timeout=5)
            if proc.is_alive():
                proc.kill()


@contextlib.contextmanager
def process_pool(workers: int) -> Iterator[ProcessPoolExecutor]:
    """lpopt's own pool of ``workers`` spawned processes (:func:`worker_init` ties each to
    this process), shut down when the block ends, and stopped at once (queued tasks
    cancelled, workers terminated) when it ends by an exception.

    Spawned, not forked: a worker starts from a fresh interpreter instead of a copy of the
    parent, so the memory of all processes together does not count the parent's arrays once
    per worker. Isolated (:func:`lpopt._isolate.isolate_multiprocessing`): a worker imports
    nothing from the working folder.
    """
    workers = check_workers(int(workers), "workers")
    isolate_multiprocessing()
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                               initializer=worker_init, initargs=(os.getpid(),))
    try:
        yield pool
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def run_pool(pool: ProcessPoolExecutor, fn: Callable, args: Iterable[tuple],
             on_result: Callable, *, window: int) -> None:
    """Run ``fn(*a)`` for every ``a`` of ``args`` on ``pool``, at most ``window`` in flight.

    ``on_result(i, result)`` is called in the calling thread as each task finishes (``i``
    is the task's index in ``args``). ``fn`` must pickle by reference (a module-level
    function or a ``functools.partial`` of one). An exception leaves through the
    :func:`process_pool` block, which stops the pool.
    """
    it = iter(enumerate(args))
    pending: dict = {}  # future -> task index

    def submit_one() -> bool:
        try:
            i, a = next(it)
        except StopIteration:
            return False
        pending[pool.submit(fn, *a)] = i
        return True

    while len(pending) < max(1, window) and submit_one():
        pass
    while pending:
        done, _ = wait(list(pending), return_when=FIRST_COMPLETED)
        for fut in done:
            i = pending.pop(fut)
            on_result(i, fut.result())
            submit_one()


#: Linux prctl option: the signal a process gets when its parent dies (<linux/prctl.h>).
_PR_SET_PDEATHSIG = 1
#: Seconds between the fallback watchdog's checks that the parent is still there.
_WATCHDOG_PERIOD_S = 0.5


def set_parent_death_signal() -> bool:
    """Ask Linux to SIGKILL this process when its parent dies; False where unsupported."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int) -> None:
    while True:
        if os.getppid() != parent_pid:
            os._exit(1)
        time.sleep(_WATCHDOG_PERIOD_S)


def worker_init(parent_pid: int) -> None:
    """Initializer of every process-pool worker: end when the parent ends, whatever kills it.

    On Linux the kernel SIGKILLs the worker when its parent dies (``PR_SET_PDEATHSIG``); a
    daemon thread that exits when ``os.getppid()`` changes (the worker was re-parented)
    covers other systems. The parent may have died before the prctl took effect, hence the
    check right after it. Ctrl-C reaches the whole process group: the workers ignore it and
    the parent stops them. SIGTERM ends a worker at once.
    """
    set_parent_death_signal()
    if os.getppid() != parent_pid:
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="lpopt-parent-watch",
                     daemon=True).start()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's handler, inherited by fork
