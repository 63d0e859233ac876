"""Where a campaign's units run: in this process, in a pool of local processes (the default,
one per core), or on a Dask cluster (``--scheduler tcp://HOST:PORT``, the ``[dask]`` extra).
Every backend calls the same :func:`~platoonlab.campaign.unit.run_unit` on the same tasks,
and a run's numbers depend on its point and index alone, so they all give the same bits.

Each yields :class:`~platoonlab.campaign.unit.UnitOutput` as units finish, in any order,
and keeps at most a few units in flight per worker so that results do not pile up in memory.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Iterator

from ..core.errors import InputError
from .unit import UnitOutput, UnitTask, run_unit


def local_cores() -> int:
    """The cores this process may use (not the one-thread setting of a worker)."""
    import os

    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class InlineBackend:
    """Every unit in this process, one after the other (``--jobs 1``)."""

    description = "this process"
    workers = 1

    def run(self, tasks: Iterable[UnitTask]) -> Iterator[UnitOutput]:
        for task in tasks:
            yield run_unit(task)

    def close(self) -> None:
        pass


class PoolBackend:
    """A pool of ``jobs`` local processes (spawned: a clean interpreter each, no forked threads).
    A worker that dies (killed, out of memory) takes the pool down with it: the pool is
    started again and the units that were in flight run again, up to ``RETRIES`` times each."""

    RETRIES = 2

    def __init__(self, jobs: int):
        self.workers = jobs
        self.description = f"{jobs} local processes"
        self.restarts = 0
        self._pool = self._start()

    def _start(self):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        from .heap import keep_freed_memory

        return ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=keep_freed_memory)

    def run(self, tasks: Iterable[UnitTask]) -> Iterator[UnitOutput]:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        queue = iter(tasks)
        retry: list[UnitTask] = []
        failures: dict[str, int] = {}
        in_flight: dict = {}  # future -> task
        while True:
            while len(in_flight) < 2 * self.workers:
                task = retry.pop() if retry else next(queue, None)
                if task is None:
                    break
                in_flight[self._pool.submit(run_unit, task)] = task
            if not in_flight:
                return
            finished, _ = wait(in_flight, return_when=FIRST_COMPLETED)
            broken = False
            for future in finished:
                task = in_flight.pop(future)
                try:
                    output = future.result()
                except BrokenProcessPool:
                    broken = True
                    retry.append(task)
                    continue
                yield output
            if broken:  # every unit still in flight is lost with the pool
                retry += list(in_flight.values())
                in_flight.clear()
                for task in retry:
                    failures[task.name] = failures.get(task.name, 0) + 1
                    if failures[task.name] > self.RETRIES:
                        raise RuntimeError(f"unit {task.name} lost its worker {failures[task.name]} times (out of "
                                           "memory?); the finished units are kept: run the same command again "
                                           "to resume") from None
                self._pool.shutdown(wait=True, cancel_futures=True)
                self._pool = self._start()
                self.restarts += 1

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class ClusterLost(Exception):
    """The Dask scheduler went away mid-campaign (the driver says what is kept, and how to resume)."""


#: ``[scheme://]host:port``: what a Dask scheduler's address looks like.
_ADDRESS = re.compile(r"^(?:(tcp|tls|ws|wss|ucx)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):(\d{1,5})$")


def check_address(address: str) -> None:
    """Refuse at once what no scheduler can be reached at (a malformed address, a host no
    resolver knows), instead of a 20-40 s timeout and a traceback."""
    import socket

    match = _ADDRESS.match(address.strip())
    if match is None or not 0 < int(match.group(3)) < 65536:
        raise InputError(f"{address!r} is not a Dask scheduler address (tcp://HOST:PORT)", field="--scheduler")
    host, port = match.group(2).strip("[]"), int(match.group(3))
    try:
        socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError) as exc:
        raise InputError(f"cannot resolve the host of {address}: {getattr(exc, 'strerror', None) or exc}",
                         field="--scheduler") from None
    try:  # a refused port is known at once (distributed would retry it until its timeout)
        socket.create_connection((host, port), timeout=DaskBackend.CONNECT_TIMEOUT).close()
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address}: {exc.strerror or exc}",
                         field="--scheduler") from None


def _quiet_distributed() -> None:
    """distributed logs every lost connection with its traceback (and a half-made Client's
    finalizer fails at exit): the driver reports a lost cluster itself, in one line."""
    import logging
    import sys

    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in ("distributed", "tornado")]
    for name in ["distributed", "tornado", *names]:  # its own config gives some a level of their own
        logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    default = sys.unraisablehook

    def hook(unraisable):
        if (getattr(type(unraisable.object), "__module__", None) or "").startswith("distributed"):
            return
        default(unraisable)
    sys.unraisablehook = hook


def _stderr(line: str) -> None:
    import sys

    print(line, file=sys.stderr, flush=True)


class DaskBackend:
    """Units as tasks of a Dask distributed scheduler; a worker lost mid-unit has its units
    run again elsewhere by the scheduler (a unit is a pure function of its task). A scheduler
    with no worker is waited for, saying so every NOTICE_EVERY seconds; a lost scheduler ends
    the run with :class:`ClusterLost` (the finished units are kept by the driver)."""

    CONNECT_TIMEOUT = 5.0  # [s] to reach a scheduler that resolves
    NOTICE_EVERY = 30.0  # [s] between 'no workers yet' lines

    def __init__(self, address: str, timeout: float | None = None, say=_stderr):
        try:
            from distributed import Client
        except ImportError:
            from ..core.extras import install_command

            raise InputError(f"needs the optional package 'distributed': {install_command('dask')}",
                             field="--scheduler") from None
        check_address(address)
        _quiet_distributed()
        self.address = address
        try:
            self._client = Client(address, timeout=timeout or self.CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot reach the Dask scheduler at {address}: {exc}", field="--scheduler") from None
        workers = self._wait_for_workers(say)
        self.workers = max(1, sum(w.get("nthreads", 1) for w in workers.values()))
        self.description = f"Dask at {address} ({len(workers)} workers, {self.workers} threads)"
        import uuid

        self._tag = uuid.uuid4().hex[:12]  # task keys unique to this driver

    def _wait_for_workers(self, say) -> dict:
        import time

        start = time.monotonic()
        while True:
            workers = self._client.scheduler_info().get("workers", {})
            if workers:
                return workers
            waited = time.monotonic() - start
            say(f"the Dask scheduler at {self.address} has no workers; waiting for one ({waited:.0f} s so far, "
                "Ctrl-C to stop)")
            try:
                self._client.wait_for_workers(1, timeout=self.NOTICE_EVERY)
            except TimeoutError:
                continue
            except OSError as exc:
                raise InputError(f"lost the Dask scheduler at {self.address} while waiting for workers: {exc}",
                                 field="--scheduler") from None

    def run(self, tasks: Iterable[UnitTask]) -> Iterator[UnitOutput]:
        from asyncio import CancelledError
        from concurrent.futures import CancelledError as FutureCancelled

        from distributed import as_completed

        queue = iter(tasks)

        def submit():
            task = next(queue, None)
            if task is None:
                return None
            # pure=False: a unit is never served from another campaign's cache by key.
            return self._client.submit(run_unit, task, pure=False, retries=2, key=f"platoonlab-{self._tag}-{task.name}")

        try:
            first = [f for f in (submit() for _ in range(2 * self.workers)) if f is not None]
            if not first:
                return
            futures = as_completed(first, loop=self._client.loop)
            del first
            for future in futures:
                output = future.result()
                del future  # the scheduler forgets the result once no one holds its future
                yield output
                more = submit()
                if more is not None:
                    futures.add(more)
        except (CancelledError, FutureCancelled, OSError, TimeoutError) as exc:  # FutureCancelledError, CommClosed
            if self._client.status == "running" and "connection" not in str(exc).lower():
                raise
            raise ClusterLost(f"lost the Dask scheduler at {self.address} ({type(exc).__name__})") from None

    def close(self) -> None:
        try:
            self._client.close(timeout=2)
        except Exception:  # noqa: BLE001 - a lost scheduler: nothing left to close cleanly
            pass


def make_backend(jobs: int | None, scheduler: str | None):
    """The backend the options ask for (``--jobs`` and ``--scheduler`` exclude each other)."""
    if scheduler is not None:
        if jobs is not None:
            raise InputError("--jobs is for the local pool; a Dask cluster's size is its workers'", field="--jobs")
        return DaskBackend(scheduler)
    jobs = local_cores() if jobs is None else jobs
    if jobs < 1:
        raise InputError("must be at least 1", field="--jobs")
    if jobs == 1:
        from .heap import keep_freed_memory

        keep_freed_memory()  # the units run in the sweep command's own process
        return InlineBackend()
    return PoolBackend(jobs)
