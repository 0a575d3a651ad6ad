"""Where chunks of independent work run: in this process, a local process pool, or Dask.

:func:`map_ordered` returns results in the order of the chunks whatever the executor, so the
tables do not depend on it. Chunks should take a second or more (a process-pool task costs
about 0.2 ms, a Dask task 2-3 ms; TRAPS.md). Local pools fork where the platform can (the
workers then need no imports: forkserver cost 1.5 s of imports per worker, measured) and the
chunked work uses no numba threads; elsewhere they use ``spawn``.
"""

from __future__ import annotations

import gc
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from mocapik.errors import MocapikError

T = TypeVar("T")
R = TypeVar("R")
S = TypeVar("S")


class ExecutionError(MocapikError):
    """The executor cannot be used (bad worker count, unreachable scheduler)."""


@dataclass(frozen=True)
class Execution:
    """How to run parallel work.

    Attributes:
        workers: local worker processes (and threads in compiled stages); 1 = serial.
        scheduler: a Dask scheduler address (``tcp://host:port``); overrides ``workers``.
    """

    workers: int = 1
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if self.workers < 1:
            raise ExecutionError(f"--workers must be at least 1, got {self.workers}")


def default_workers() -> int:
    """The number of cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def freeze_long_lived() -> None:
    """Move every object so far out of the garbage collector's reach.

    Called before forking workers, and by the pipeline before each stage. Full collections
    otherwise walk the million-odd objects of the imported libraries and of the earlier
    stages' results again and again: 0.7 s of a 1-worker run and 0.2 s per collection in a
    forked figure worker, measured, where walking them also copies the parent's pages. The
    objects stay alive as before; only cycles among them are never collected, and the
    modules and stage results they are made of live for the whole run.
    """
    gc.freeze()


class Forked(Generic[R]):
    """``fn(*args)`` running in a forked process; :meth:`result` waits for it.

    The result (or exception) comes back through a pipe. Unlike a process pool, this starts
    no thread in this process, which forks its worker pools later. Fork only (check
    :func:`can_fork`); start it while this process runs no other thread.
    """

    def __init__(self, fn: Callable[..., R], *args: Any) -> None:
        context = multiprocessing.get_context("fork")
        self._name = getattr(fn, "__name__", "a function")
        self._receive, send = context.Pipe(duplex=False)
        freeze_long_lived()
        self._process = context.Process(target=_call_and_send, args=(send, fn, args),
                                        daemon=True)  # fmt: skip
        self._process.start()
        send.close()
        self._outcome: tuple[bool, Any] | None = None  # (returned, its value or exception)

    def result(self) -> R:
        """``fn``'s return value, once it has returned; its exception if it raised."""
        if self._outcome is None:
            try:
                self._outcome = self._receive.recv()
            except EOFError:
                self._process.join()  # for its exit code
                self._outcome = (False, ExecutionError(
                    f"the forked process running {self._name} ended without a result "
                    f"(exit code {self._process.exitcode})"))  # fmt: skip
            finally:
                self._receive.close()
                self._process.join()
        ok: bool = self._outcome[0]
        value: Any = self._outcome[1]
        if not ok:
            raise value
        return value  # type: ignore[no-any-return]


def can_fork() -> bool:
    """Whether this platform starts processes by fork."""
    return "fork" in multiprocessing.get_all_start_methods()


def _call_and_send(send: Any, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
    try:
        out = (True, fn(*args))
    except BaseException as exc:  # handed to the caller, which raises it
        out = (False, exc)
    send.send(out)
    send.close()


def chunked(items: Sequence[T], n_chunks: int) -> list[list[T]]:
    """``items`` in ``n_chunks`` contiguous, nearly equal, non-empty pieces."""
    n = max(1, min(n_chunks, len(items)))
    size, extra = divmod(len(items), n)
    out, start = [], 0
    for k in range(n):
        stop = start + size + (k < extra)
        out.append(list(items[start:stop]))
        start = stop
    return [c for c in out if c]


def map_ordered(
    fn: Callable[[T], R],
    chunks: Sequence[T],
    execution: Execution,
    progress: Callable[[int, int], None] | None = None,
    while_waiting: Callable[[], None] | None = None,
) -> list[R]:
    """``[fn(c) for c in chunks]``, run as ``execution`` says; results in chunk order.

    ``while_waiting``: work for this process while the workers run the chunks (it is called
    once every worker has started; in serial runs it is not called).
    """
    total = len(chunks)
    if execution.scheduler:
        return _dask_map(fn, chunks, execution.scheduler, progress, while_waiting)
    if execution.workers <= 1 or total <= 1:
        results = []
        for k, chunk in enumerate(chunks):
            results.append(fn(chunk))
            if progress is not None:
                progress(k + 1, total)
        return results
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    context = multiprocessing.get_context(method)
    if method == "fork":
        freeze_long_lived()
    with ProcessPoolExecutor(max_workers=min(execution.workers, total),
                             mp_context=context) as pool:  # fmt: skip
        futures = [pool.submit(fn, c) for c in chunks]  # a fork pool starts all at once
        if while_waiting is not None:
            while_waiting()
        results = []
        for k, fut in enumerate(futures):
            results.append(fut.result())
            if progress is not None:
                progress(k + 1, total)
    return results


def map_chained(
    first: Callable[[T], R],
    items: Sequence[T],
    then: Callable[[int, R], Any],
    second: Callable[[Any], S],
    workers: int,
    progress: tuple[Callable[[int, int], None] | None, Callable[[int], None] | None] = (None, None),
    while_waiting: Callable[[], None] | None = None,
    prepare: Callable[[], None] | None = None,
) -> tuple[list[R], dict[int, S]]:
    """``first`` on every item, and ``second`` on each of its results, with no barrier between.

    ``then(k, first(items[k]))`` gives item ``k``'s second task (None: it has none), queued
    behind the first tasks once every item is taken: no worker waits for the slowest first
    task, and the second tasks balance the workers at the end.
    This process first runs ``prepare()`` (what the second tasks need set up, such as
    compiled code) and ``while_waiting()`` (more work of its own), with ``workers - 1`` processes
    forked beforehand taking first tasks beside it; then a pool of ``workers`` processes,
    which inherits what ``prepare`` set up, takes the remaining first tasks and every second
    one. So no core waits for ``prepare``, and no more processes than ``workers`` are busy at
    a time (more, measured, slowed every task). Items are taken in order, by whichever
    process is free. Returns the first results in item order and the second ones by item
    index. ``progress``: called with (first tasks done, items) and with (second tasks done).
    Fork only (see :func:`can_fork`); start it while this process runs no other thread.

    Raises:
        the first exception of a task; ExecutionError if a worker died.
    """
    from concurrent.futures import FIRST_COMPLETED, Future, wait
    from concurrent.futures.process import BrokenProcessPool
    from multiprocessing.connection import wait as wait_connections

    context = multiprocessing.get_context("fork")
    freeze_long_lived()
    firsts: dict[int, R] = {}
    seconds: dict[int, S] = {}
    n = max(1, min(workers, len(items)))
    shared = _Shared(context.Value("l", 0), context.Value("b", 0), first, items)
    readers, processes = [], []
    for _ in range(n - 1):  # forked before any thread starts here (no pool yet)
        receive, send = context.Pipe(duplex=False)
        process = context.Process(target=_take_items, args=(send, shared), daemon=True)
        process.start()
        send.close()
        readers.append(receive)
        processes.append(process)
    owner: dict[Any, Any] = dict(zip(readers, processes, strict=True))
    woken, wake = os.pipe()  # a pool task is done: wakes the wait below

    def wake_up(_: Future[Any]) -> None:
        os.write(wake, b".")

    def got_first(k: int, value: R) -> None:
        firsts[k] = value
        task = then(k, value)
        if task is not None:
            backlog.append((k, task))
        if progress[0] is not None:
            progress[0](len(firsts), len(items))

    def send_backlog(pool: ProcessPoolExecutor) -> None:
        for k, task in backlog:
            fut = pool.submit(second, task)
            pending[fut] = k
            fut.add_done_callback(wake_up)
        backlog.clear()

    def take_more(pool: ProcessPoolExecutor) -> None:
        fut = pool.submit(_take_one)
        taking.add(fut)
        fut.add_done_callback(wake_up)

    # Second tasks wait here until every item is taken: they go behind the first tasks, so
    # the run ends on many short second tasks, spread over the workers, and not on the last
    # item's two tasks in a row while the other workers have nothing left (measured: 0.25 s
    # with one of two cores idle at paper size).
    backlog: list[tuple[int, Any]] = []
    pending: dict[Future[Any], int] = {}  # second tasks
    taking: set[Future[Any]] = set()  # first tasks of the pool
    try:
        if prepare is not None:
            prepare()
        if while_waiting is not None:
            while_waiting()
        shared.stop.value = 1  # the early workers finish the item in hand and end
        with ProcessPoolExecutor(max_workers=n, mp_context=context, initializer=_share,
                                 initargs=(shared,)) as pool:  # fmt: skip
            for _ in range(n):
                take_more(pool)
            running: list[Any] = list(readers)
            while running or pending or taking or backlog:
                if backlog and (shared.next_item.value >= len(items) or not taking):
                    send_backlog(pool)
                for conn in wait_connections([*running, woken]):
                    if conn == woken:
                        os.read(woken, 4096)
                        continue
                    message = _receive_first(conn, owner[conn])
                    if message is None:  # that worker has ended
                        running.remove(conn)
                    else:
                        got_first(message[0], message[1])
                done, _ = wait(taking, timeout=0, return_when=FIRST_COMPLETED)
                for fut in done:
                    taking.discard(fut)
                    taken = fut.result()
                    if taken is not None:  # else no items are left
                        got_first(taken[0], taken[1])
                        take_more(pool)
                done, _ = wait(pending, timeout=0, return_when=FIRST_COMPLETED)
                for fut in sorted(done, key=lambda f: pending[f]):
                    seconds[pending.pop(fut)] = fut.result()
                    if progress[1] is not None:
                        progress[1](len(seconds))
    except BrokenProcessPool:
        raise ExecutionError("a worker process ended abruptly (killed, or out of memory?)"
                             ) from None  # fmt: skip
    finally:  # the pool has shut down: no callback writes to the pipe any more
        os.close(woken)
        os.close(wake)
        for process in processes:
            if process.is_alive():
                process.terminate()
            process.join()
        for conn in readers:
            conn.close()
    return [firsts[k] for k in range(len(items))], seconds


@dataclass(frozen=True)
class _Shared:
    """What :func:`map_chained`'s workers share: inherited when forked, never pickled."""

    next_item: Any  # multiprocessing.Value: the index of the next item to take
    stop: Any  # multiprocessing.Value: set once the pool takes over
    first: Callable[[Any], Any]
    items: Sequence[Any]

    def take(self) -> int | None:
        """The next item's index, now the caller's (None: no items are left)."""
        with self.next_item.get_lock():
            k = int(self.next_item.value)
            if k >= len(self.items):
                return None
            self.next_item.value = k + 1
        return k


_SHARED: list[_Shared] = []  # in a pool worker of map_chained: set by its initializer


def _share(shared: _Shared) -> None:
    _SHARED[:] = [shared]


def _take_one() -> tuple[int, Any] | None:
    """A pool task of :func:`map_chained`: the next item's first task."""
    shared = _SHARED[0]
    k = shared.take()
    return None if k is None else (k, shared.first(shared.items[k]))


def _take_items(send: Any, shared: _Shared) -> None:
    """An early worker of :func:`map_chained`: takes items until the pool takes over."""
    while not shared.stop.value:
        k = shared.take()
        if k is None:
            break
        try:
            out: tuple[int, bool, Any] = (k, True, shared.first(shared.items[k]))
        except BaseException as exc:  # handed to the caller, which raises it
            out = (k, False, exc)
        try:
            send.send(out)
        except Exception as exc:  # an unpicklable result or exception
            send.send((k, False, ExecutionError(f"item {k}'s result cannot be sent back: {exc}")))
        if not out[1]:
            break
    send.send(None)
    send.close()


def _receive_first(conn: Any, process: Any) -> tuple[int, Any] | None:
    """An early worker's next (item index, result); None once it has ended."""
    try:
        message = conn.recv()
    except EOFError:
        process.join()
        raise ExecutionError(f"a worker process ended abruptly, without its results "
                             f"(exit code {process.exitcode})") from None  # fmt: skip
    if message is None:
        return None
    k, ok, value = message
    if not ok:
        raise value
    return k, value


def _dask_map(fn: Callable[[Any], R], chunks: Sequence[Any], address: str,
              progress: Callable[[int, int], None] | None,
              while_waiting: Callable[[], None] | None) -> list[R]:  # fmt: skip
    try:
        from distributed import Client
    except ImportError:
        raise ExecutionError("--scheduler needs Dask: pip install 'mocapik[dask]'") from None
    try:
        client = Client(address, timeout=10, set_as_default=False)  # type: ignore[no-untyped-call]
    except OSError as exc:
        raise ExecutionError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:
        futures = client.map(fn, list(chunks), pure=False)
        if while_waiting is not None:
            while_waiting()
        results = []
        for k, fut in enumerate(futures):  # in order: the results' order is the chunks'
            results.append(fut.result())
            if progress is not None:
                progress(k + 1, len(futures))
        return results
    finally:
        client.close()  # type: ignore[no-untyped-call]
