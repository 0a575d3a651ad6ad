"""Where independent tasks run: in this process, a local process pool, or on Dask.

:func:`map_ordered` is the one interface: every executor runs the same task function on the
same inputs and hands the results back in the order of the tasks, so the tables do not depend
on which ran them. A task should take a second or more (a process-pool task costs about
0.2 ms, a Dask task 2-3 ms). Local pools fork where the platform can, so the workers inherit
what this process has imported and compiled; elsewhere they spawn.

A local worker dies with the process that started it (Linux ``PR_SET_PDEATHSIG``, and a check
that the parent is still the one that forked it): a killed run leaves no worker behind.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import socket
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import TypeVar

from mocapik.errors import MocapikError

T = TypeVar("T")
R = TypeVar("R")

Progress = Callable[[int, int], None]  # (tasks done, tasks)
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


class ExecutionError(MocapikError):
    """The executor cannot be used (bad worker count, unreachable scheduler, a dead worker)."""


@dataclass(frozen=True)
class Execution:
    """How to run independent tasks.

    Attributes:
        workers: local worker processes (and threads in compiled stages); 1 = serial.
        scheduler: a Dask scheduler address (``tcp://host:port``); overrides ``workers``.
    """

    workers: int = 1
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or self.workers < 1:
            raise ExecutionError(f"--workers must be a whole number of at least 1, "
                                 f"got {self.workers!r}")  # fmt: skip

    @property
    def local_workers(self) -> int:
        """Processes this machine may use for work that stays local (1 with a scheduler)."""
        return 1 if self.scheduler else self.workers


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def map_ordered(fn: Callable[[T], R], tasks: Sequence[T], execution: Execution,
                progress: Progress | None = None) -> list[R]:  # fmt: skip
    """``[fn(t) for t in tasks]``, run as ``execution`` says; results in task order.

    ``progress(done, total)`` is called as results arrive, in order.

    Raises:
        the first task's exception (in task order); ExecutionError if a worker died.
    """
    if execution.scheduler:
        return _dask_map(fn, tasks, execution.scheduler, progress)
    if execution.workers <= 1 or len(tasks) <= 1:
        results = []
        for k, task in enumerate(tasks):
            results.append(fn(task))
            if progress is not None:
                progress(k + 1, len(tasks))
        return results
    return _pool_map(fn, tasks, execution.workers, progress)


def _pool_map(fn: Callable[[T], R], tasks: Sequence[T], workers: int,
              progress: Progress | None) -> list[R]:  # fmt: skip
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(method)
    try:
        with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=context,
                                 initializer=_die_with_parent,
                                 initargs=(os.getpid(),)) as pool:  # fmt: skip
            futures = [pool.submit(fn, task) for task in tasks]
            results = []
            try:
                for k, fut in enumerate(futures):
                    results.append(fut.result())
                    if progress is not None:
                        progress(k + 1, len(tasks))
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
            return results
    except BrokenProcessPool:
        raise ExecutionError("a worker process ended abruptly (killed, or out of memory?)"
                             ) from None  # fmt: skip


def _die_with_parent(parent_pid: int) -> None:
    """Pool initializer: end this worker when the process that started it ends."""
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the line above took effect
        os._exit(1)


def _dask_map(fn: Callable[[T], R], tasks: Sequence[T], address: str,
              progress: Progress | None) -> list[R]:  # fmt: skip
    try:
        from distributed import Client
    except ImportError:
        raise ExecutionError("--scheduler needs Dask: pip install 'mocapik[dask]'") from None
    _refused(address)
    try:
        client = Client(address, timeout=10, set_as_default=False)  # type: ignore[no-untyped-call]
    except OSError as exc:
        raise ExecutionError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        futures = client.map(fn, list(tasks), pure=False)
        results = []
        for k, fut in enumerate(futures):  # in order: the results' order is the tasks'
            results.append(fut.result())
            if progress is not None:
                progress(k + 1, len(futures))
        return results
    finally:
        client.close()  # type: ignore[no-untyped-call]


def _refused(address: str) -> None:
    """Raise at once where nothing listens at a ``tcp://host:port`` address.

    Dask's client retries a refused connection until its 10 s timeout; a refusal is final, so
    the user hears of it without the wait. Other schemes, and a host that does not answer,
    are left to the client.
    """
    scheme, _, rest = address.partition("://")
    host, _, port = rest.rpartition(":")
    if scheme != "tcp" or not host or not port.isdigit():
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=2.0).close()
    except ConnectionRefusedError:
        raise ExecutionError(f"cannot reach the Dask scheduler at {address}: connection "
                             "refused (is the scheduler running, on that port?)") from None
    except OSError:
        return
