"""Where chunks of nodes run: in this process, in local processes, or on dask.

An executor takes a picklable function and a list of jobs and yields
``(index, result)`` pairs as the jobs finish, in any order. The study code
saves each result as it arrives (a checkpoint) and puts the results back in
node order, so the output does not depend on the executor or on the order in
which chunks finish: each chunk is a deterministic lock-step batch whose
copies equal the same copies run alone.

Choose one by name with :func:`make_executor`:

- ``"inprocess"`` (default): one chunk after another in this process.
- ``"processes"`` or ``"processes:N"``: a pool of N local worker processes
  (default: the CPU count), started with ``spawn``.
- ``"dask"``: a local ``dask.distributed`` cluster on 127.0.0.1, one
  single-threaded worker process per CPU, closed afterwards.
- ``"dask://HOST:PORT"`` (or ``tcp://HOST:PORT``): connect to a running
  scheduler (it must answer within :data:`CONNECT_TIMEOUT_S`); the workers
  must have terramech installed.

Dask is the optional ``dask`` extra (``pip install terramech[dask]``).

Every executor is a context manager with an idempotent :meth:`close`.

>>> with make_executor("inprocess") as ex:
...     sorted(ex.map(abs, [-2, 3]))
[(0, 2), (1, 3)]
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from terramech.errors import InputError

__all__ = [
    "EXECUTOR_NAMES",
    "DaskExecutor",
    "Executor",
    "InProcessExecutor",
    "ProcessExecutor",
    "make_executor",
]

#: Seconds a running dask scheduler has to answer before it is reported unreachable.
CONNECT_TIMEOUT_S = 5.0

#: The executor names :func:`make_executor` accepts (besides dask://HOST:PORT).
EXECUTOR_NAMES = ("inprocess", "processes", "processes:N", "dask", "dask://HOST:PORT")

#: progress(job_index, fraction) as a job runs; only the in-process executor
#: can report from inside a job.
Progress = Callable[[int, float], None]


class Executor:
    """Runs jobs and yields their results as they finish."""

    #: A short description for messages (``"in-process"``, ``"dask at ..."``).
    description = "executor"
    #: Whether a job's result would cross a process boundary: a study then
    #: has each chunk saved by its worker and only the file's path sent back.
    ships_results = False

    @property
    def slots(self) -> int:
        """Jobs it runs at once (worker processes or threads)."""
        return 1

    def map(
        self, fn: Callable, jobs: Sequence, progress: Progress | None = None
    ) -> Iterator[tuple[int, object]]:
        """Yield ``(index, fn(jobs[index]))`` for every job, as each finishes.

        Args:
            fn: a module-level (picklable) function of one job.
            jobs: the jobs (picklable).
            progress: where the executor can, it calls ``progress(index,
                fraction)`` while a job runs; ``fn`` then receives it as its
                ``progress`` keyword.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Release the workers; calling it again does nothing."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class InProcessExecutor(Executor):
    """One job after another, in this process."""

    description = "in-process"

    def map(self, fn, jobs, progress=None):  # noqa: D102
        for i, job in enumerate(jobs):
            if progress is None:
                yield i, fn(job)
            else:
                yield i, fn(job, progress=lambda f, i=i: progress(i, f))


def _worker_init(parent: int) -> None:
    """A worker's start: Ctrl+C is the parent's to handle; die with the parent.

    Ctrl+C in a terminal reaches the whole process group: the workers ignore
    it (the parent stops them) instead of each printing a traceback. A
    worker whose parent is gone (SIGKILL: no chance to stop the pool) would
    otherwise wait for work for good: a daemon thread watches the parent's
    pid and ends the worker once it changes.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(_WATCH_INTERVAL_S)
        os.kill(os.getpid(), signal.SIGKILL)  # no clean-up left to wait for

    threading.Thread(target=watch, name="terramech-parent-watch", daemon=True).start()


#: How often a worker checks that its parent is alive [s].
_WATCH_INTERVAL_S = 0.5


class ProcessExecutor(Executor):
    """A pool of local worker processes (``spawn``: no state inherited).

    Workers ignore Ctrl+C (the parent stops them) and exit within a second
    of their parent's death, SIGKILL included.

    Args:
        workers: the number of processes (None: the CPU count).
    """

    def __init__(self, workers: int | None = None):
        if workers is None:
            workers = os.cpu_count() or 1
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise InputError(
                "executor",
                f"processes:N needs an integer N >= 1; got {workers!r}. Give the "
                "number of worker processes, or processes for one per CPU.",
            )
        self.workers = workers
        self.description = f"{workers} local processes"
        self.ships_results = True
        self._pool: ProcessPoolExecutor | None = None

    @property
    def slots(self) -> int:  # noqa: D102
        return self.workers

    def map(self, fn, jobs, progress=None):  # noqa: D102
        del progress  # a worker cannot report from inside a job
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_worker_init,
                initargs=(os.getpid(),),
            )
        futures = {self._pool.submit(fn, job): i for i, job in enumerate(jobs)}
        try:
            for future in as_completed(futures):
                yield futures[future], future.result()
        except BaseException:  # Ctrl+C or a failed job: do not wait for the rest
            self._terminate()
            raise
        finally:
            for future in futures:
                future.cancel()

    def _terminate(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        processes = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:  # the chunks they run are lost: not checkpointed
            process.terminate()
        for process in processes:
            process.join(timeout=5.0)

    def close(self) -> None:  # noqa: D102
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """Jobs on a ``dask.distributed`` cluster: a local one, or a running one.

    Args:
        address: ``"tcp://HOST:PORT"`` of a running scheduler, or None to
            start a local cluster on 127.0.0.1.
        workers: worker processes of a local cluster (default: CPU count).
        processes: local workers as processes (True) or threads in this
            process (False: quick to start, for tests).
        connect_timeout: seconds to wait for a running scheduler to answer.

    Raises:
        terramech.errors.InputError: dask missing, or no scheduler answering
            at ``address``.
    """

    def __init__(
        self,
        address: str | None = None,
        *,
        workers: int | None = None,
        processes: bool = True,
        connect_timeout: float = CONNECT_TIMEOUT_S,
    ):
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            raise InputError(
                "executor",
                "dask needs dask.distributed; got no such module. Install the extra: "
                "pip install 'terramech[dask]'.",
            ) from None
        self._cluster = None
        if address is None:
            # Worker processes talk TCP on the loopback only; worker threads
            # use dask's in-process transport (no sockets at all).
            network = {"host": "127.0.0.1"} if processes else {}
            self._cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=None,
                **network,
            )
            self.client = Client(self._cluster)
            self.description = "a local dask cluster"
        else:
            try:
                self.client = Client(address, timeout=connect_timeout)
            except (OSError, TimeoutError) as error:
                raise InputError(
                    "executor",
                    f"must be the address of a running dask scheduler; got "
                    f"{address!r}, which did not answer within {connect_timeout:g} s "
                    f"({type(error).__name__}). Start one (dask scheduler) or check "
                    "the host and port.",
                ) from None
            self.description = f"the dask scheduler at {address}"

    #: Tasks held by the scheduler at once, per worker thread: enough to
    #: keep every worker busy, few enough that a study of 10^5 chunks does
    #: not slow the scheduler down (it does with that many in flight).
    IN_FLIGHT_PER_THREAD = 4

    ships_results = True

    @property
    def slots(self) -> int:  # noqa: D102
        return sum(self.client.nthreads().values()) or 1

    def map(self, fn, jobs, progress=None):  # noqa: D102
        from dask.distributed import as_completed as dask_completed

        del progress
        threads = sum(self.client.nthreads().values()) or 1
        limit = max(8, self.IN_FLIGHT_PER_THREAD * threads)
        queue = iter(enumerate(jobs))
        flight: dict = {}  # future key -> (job index, future), the tasks in flight

        def submit() -> object | None:
            nxt = next(queue, None)
            if nxt is None:
                return None
            future = self.client.submit(fn, nxt[1], pure=False)
            flight[future.key] = nxt[0], future
            return future

        first = [f for f in (submit() for _ in range(limit)) if f is not None]
        # with_results: each result is fetched as its task ends, not by one
        # blocking round trip per result from this thread.
        done = dask_completed(first, with_results=True)
        try:
            for future, result in done:
                more = submit()  # the next task before this result is handled
                if more is not None:
                    done.add(more)
                i, _ = flight.pop(future.key)
                yield i, result
        finally:
            self.client.cancel([f for _, f in flight.values()])

    def close(self) -> None:  # noqa: D102
        if self.client is not None:
            self.client.close()
            self.client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


def make_executor(name: str | None) -> Executor:
    """An executor by name (see the module docstring).

    Raises:
        terramech.errors.InputError: an unknown name, a bad worker count, or
            dask missing.
    """
    if name is None or name == "inprocess":
        return InProcessExecutor()
    if name == "processes" or name.startswith("processes:"):
        count = name.partition(":")[2]
        if name.endswith(":") or (count and (not count.isdigit() or int(count) < 1)):
            raise InputError(
                "executor",
                f"processes:N needs an integer N >= 1; got {name!r}. Give the number "
                "of worker processes, or processes for one per CPU.",
            )
        return ProcessExecutor(int(count) if count else None)
    if name == "dask":
        return DaskExecutor()
    for prefix in ("dask://", "tcp://"):
        if name.startswith(prefix):
            hostport = name.removeprefix(prefix)
            host, _, port = hostport.rpartition(":")
            if (
                not host
                or not port.isdigit()
                or not 1 <= int(port) <= 65535
                or any(c.isspace() or c in "/?#@" for c in host)
            ):
                raise InputError(
                    "executor",
                    f"must read dask://HOST:PORT with a port in [1, 65535]; got "
                    f"{name!r}. Give the scheduler's address, e.g. "
                    "dask://10.0.0.5:8786.",
                )
            return DaskExecutor(f"tcp://{hostport}")
    raise InputError(
        "executor", f"must be one of {', '.join(EXECUTOR_NAMES)}; got {name!r}."
    )
