"""Where the runs of a sweep execute: local worker processes, or a Dask distributed cluster.

libsumo holds one simulation per process, and a run may hang or crash its process, so every run executes
in a **run process**: a long-lived child Python (``python -c 'from cosim.experiment.executors import
child_main; child_main()'``) that imports cosim once, then runs one run at a time sent to it over a pipe.
Its owner waits for the result with the run's wall-time limit; a run over the limit is ended by killing
the child (a pool cannot cancel a running task, a process can be killed), becomes a failed row with error
``"timed out after S s"``, and a fresh child takes its place. A child is also replaced when it dies
(segfault, out of memory) or when a simulation is still open after its run, so a run never starts in a
process that has another simulation open. Reusing children saves 1.5-3 s of imports per run (a run of
the bundled scenarios takes 0.5-20 s). Children run numerical libraries single-threaded
(``OMP_NUM_THREADS=1`` and friends, unless set): the parallelism is the processes.

* :class:`LocalExecutor`: ``workers`` run processes on this machine, each driven by one thread of the
  sweep (the threads only wait on pipes).
* :class:`DaskExecutor`: the same runs as Dask tasks (``distributed.Client(address)``). Dask workers run
  tasks in threads; a task does not run SUMO in the worker but in a run process owned by the worker
  thread executing it (one per thread, kept between tasks). So any ``--nthreads`` is safe, and
  ``--nthreads`` is the number of simultaneous runs on that machine (e.g. ``dask worker ADDRESS
  --nthreads 2`` on a 2-core machine). Timeouts work on the cluster as locally. Tasks and results are
  small; each run writes its files itself, so **the results folder must be on a file system shared by
  the sweep and every worker, under the same path**, and every worker needs the same cosim installed.

Runs that fail are retried up to ``retries`` times by the same process slot (:func:`run_with_retries`).
A child ignores SIGINT and SIGTERM (the sweep decides: a Ctrl-C reaches the whole process group, and a batch
system may signal every process of a job; both signals are blocked from before the child exists, so none
is lost in the instant before it sets its handlers) and exits when its task pipe closes or its parent dies.

Stopping (what the sweep does on SIGINT/SIGTERM, :mod:`cosim.experiment.sweep`): :meth:`stop` starts no new
run and no retry, and lets running runs finish; :meth:`abandon` kills the run processes, so the runs in
progress end without a result (no ``summary.json``; the next sweep redoes them). On a Dask cluster both
cancel every run not yet finished: runs already executing in a worker thread cannot be interrupted, they
finish there and write their folders, which a later sweep finds (so wait until the workers are idle
before rerunning, or the rerun redoes those runs alongside).
"""

from __future__ import annotations

import atexit
import concurrent.futures
import contextlib
import functools
import math
import os
import pickle
import queue
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Iterator, Protocol

from cosim.errors import InputError
from cosim.experiment.store import SUMMARY_FILE, write_json

RUN_LOG_FILE = "run.log"          # a run's stdout and stderr (SUMO messages), in its folder
PARENT_CHECK_S = 1.0              # [s] how often a child checks that its parent is alive
CHILD_EXIT_WAIT_S = 10.0          # [s] how long a child whose pipe closed may take to exit before it is killed
_HEADER = struct.Struct("!Q")     # frame length prefix of the pipe protocol
BLAS_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@dataclass(frozen=True)
class RunTask:
    """One run to execute: its key, its results folder (absolute), the labels a failed row needs
    (``scenario``, ``planner``, ``config``, ``density_veh_h_lane``, ``seed``) and the pickled ``RunSpec``
    (bytes, so that a Dask worker forwards it without importing the runner)."""

    key: str
    folder: str
    labels: dict[str, Any]
    spec: bytes


@dataclass(frozen=True)
class Outcome:
    """A finished run: its summary row (with ``key``) and how many attempts it took."""

    row: dict[str, Any]
    attempts: int


class _Stopped(Exception):
    """The run process was closed on purpose (the sweep is stopping)."""


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)  # the sweep's to handle, never a run process's
WAIT_POLL_S = 0.1  # [s] longest wait of the sweep's main thread for a run (see LocalExecutor.run)


def remove_leftovers(folder: Path) -> None:
    """Remove the temporary files (``.<name>.<random>.tmp``, :mod:`cosim.experiment.store`) an interrupted
    writer left in ``folder``; they are never read as results, this only tidies up."""
    for leftover in folder.glob(".*.tmp"):
        leftover.unlink(missing_ok=True)


# --- the pipe protocol: length-prefixed pickles ---------------------------------------------------------------
def _send(stream: BinaryIO, message: Any) -> None:
    payload = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(payload)) + payload)
    stream.flush()


def _read_exactly(fd: int, size: int, deadline: float | None) -> bytes | None:
    """``size`` bytes from ``fd``; None at end of file; TimeoutError past ``deadline`` (monotonic s)."""
    chunks, remaining = [], size
    while remaining:
        wait = None if deadline is None else max(0.0, deadline - time.monotonic())
        ready, _, _ = select.select([fd], [], [], wait)
        if not ready:
            raise TimeoutError
        chunk = os.read(fd, remaining)
        if not chunk:
            return None
        chunks.append(chunk)
        remaining -= len(chunk)
    return b"".join(chunks)


def _receive(fd: int, deadline: float | None = None) -> Any:
    """The next message on ``fd``; None at end of file (the other side is gone)."""
    header = _read_exactly(fd, _HEADER.size, deadline)
    if header is None:
        return None
    payload = _read_exactly(fd, _HEADER.unpack(header)[0], deadline)
    return None if payload is None else pickle.loads(payload)


# --- failed rows ----------------------------------------------------------------------------------------------
def failed_row(task: RunTask, error: str, wall_s: float = math.nan) -> dict[str, Any]:
    """Write ``summary.json`` of a run that failed outside the runner (timeout, crash) and return its row.
    Leftover temporary files of the interrupted run are removed; its other files are left for inspection."""
    folder = Path(task.folder)
    remove_leftovers(folder)
    summary = {**task.labels, "status": "failed", "error": error, "wall_s": wall_s, "sim_s": math.nan}
    write_json(folder / SUMMARY_FILE, summary)
    return {"key": task.key, **summary}


# --- the child: runs one run at a time ------------------------------------------------------------------------
@contextlib.contextmanager
def _output_to(log: Path) -> Iterator[None]:
    """Redirect this process's stdout and stderr (file descriptors 1 and 2, so SUMO's C++ output too)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with log.open("ab") as handle:
        os.dup2(handle.fileno(), 1)
        os.dup2(handle.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def _execute_here(task: RunTask) -> dict[str, Any]:
    """Run ``task`` in this process; any exception becomes a failed row (written to its folder)."""
    from cosim.experiment.runner import run

    folder = Path(task.folder)
    folder.mkdir(parents=True, exist_ok=True)
    remove_leftovers(folder)  # of an earlier attempt that was killed mid-write
    started = time.perf_counter()
    with _output_to(folder / RUN_LOG_FILE):
        try:
            return {"key": task.key, **run(pickle.loads(task.spec), folder, key=task.key).summary}
        except Exception as exc:  # a failed run is a row with its error; the sweep goes on
            return failed_row(task, f"{type(exc).__name__}: {exc}", time.perf_counter() - started)


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(1)  # the sweep is gone: its runs are not wanted any more


def child_main() -> None:
    """Entry point of a run process: tasks arrive on stdin, results leave on the original stdout (stdout
    itself is redirected to stderr so that nothing printed can corrupt the protocol)."""
    for number in STOP_SIGNALS:
        signal.signal(number, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)  # ignored now: a pending one is discarded
    results = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()
    from cosim.sumo.process import close_leftover_simulation, preload_libsumo

    preload_libsumo()  # the imports take seconds: pay them before saying ready
    import cosim.experiment.runner  # noqa: F401

    try:
        _send(results, "ready")
        while True:
            task = _receive(sys.stdin.fileno())
            if task is None:
                return
            row = _execute_here(task)
            reusable = close_leftover_simulation()
            _send(results, (row, reusable))
            if not reusable:
                return
    except (BrokenPipeError, ConnectionResetError):  # the owner is gone: nobody wants the result
        os._exit(1)


def _child_environment() -> dict[str, str]:
    """This process's environment with single-threaded numerical libraries (unless set otherwise): runs
    are parallel as processes, so BLAS threads would only oversubscribe the cores, and a fixed thread
    count keeps floating-point reductions, hence results, the same whatever the machine."""
    environment = dict(os.environ)
    for name in BLAS_THREAD_VARIABLES:
        environment.setdefault(name, "1")
    return environment


# --- the owner's side of a child -------------------------------------------------------------------------------
class RunProcess:
    """A run process (see the module docstring) started on first use and replaced when it cannot go on."""

    def __init__(self) -> None:
        self._child: subprocess.Popen[bytes] | None = None
        self._ready = False
        self._closed = False
        self._lock = threading.Lock()

    def start(self) -> None:
        """Start the child now (it imports in the background until the first :meth:`execute`)."""
        with self._lock:
            if self._closed:
                raise _Stopped
            if self._child is None:
                command = "from cosim.experiment.executors import child_main; child_main()"
                # the child inherits this thread's signal mask: blocked until it has set SIG_IGN
                blocked = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
                try:
                    self._child = subprocess.Popen([sys.executable, "-c", command], stdin=subprocess.PIPE,
                                                   stdout=subprocess.PIPE, env=_child_environment())
                finally:
                    signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
                self._ready = False

    def execute(self, task: RunTask, timeout_s: float | None = None) -> dict[str, Any]:
        """Run ``task`` in the child; return its summary row. The wall-time limit counts from when the
        task is handed to a ready child (a fresh child's imports are not the run's time)."""
        self.start()
        child = self._child
        if child is None or child.stdin is None or child.stdout is None:
            raise _Stopped  # closed by another thread since start()
        if not self._ready:
            if _receive(child.stdout.fileno()) != "ready":
                return self._lost(task, "the run process failed to start", math.nan)
            self._ready = True
        started = time.monotonic()
        try:
            _send(child.stdin, task)
            reply = _receive(child.stdout.fileno(), None if timeout_s is None else started + timeout_s)
        except TimeoutError:
            self._kill()
            return failed_row(task, f"timed out after {timeout_s:g} s", time.monotonic() - started)
        except (BrokenPipeError, OSError):
            reply = None
        if reply is None:
            return self._lost(task, "the run process died during the run", time.monotonic() - started)
        row, reusable = reply
        if not reusable:
            self._kill()
        return row

    def _lost(self, task: RunTask, what: str, wall_s: float) -> dict[str, Any]:
        if self._closed:
            raise _Stopped
        child, code = self._child, None
        if child is not None:
            with contextlib.suppress(subprocess.TimeoutExpired):
                code = child.wait(timeout=CHILD_EXIT_WAIT_S)  # its pipe is closed: it is exiting
        self._kill()
        reason = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
        return failed_row(task, f"{what} ({reason}; see {Path(task.folder) / RUN_LOG_FILE})", wall_s)

    def _kill(self, *, close_pipes: bool = True) -> None:
        with self._lock:
            child, self._child, self._ready = self._child, None, False
        if child is not None:
            if child.poll() is None:
                child.kill()
            child.wait()
            if close_pipes:  # not when another thread may still be reading them: it sees end of file
                for stream in (child.stdin, child.stdout):
                    with contextlib.suppress(OSError):
                        stream.close()  # type: ignore[union-attr]

    def close(self) -> None:
        """Kill the child (a run in progress is abandoned; its ``execute`` raises ``_Stopped``)."""
        self._closed = True
        self._kill(close_pipes=False)


def run_with_retries(process: RunProcess, task: RunTask, *, retries: int = 0, timeout_s: float | None = None,
                     stopping: threading.Event | None = None) -> Outcome:
    """Run ``task`` until it succeeds or has failed ``1 + retries`` times (no retry once ``stopping`` is
    set); the last attempt's row counts."""
    for attempt in range(1, retries + 2):
        row = process.execute(task, timeout_s)
        if row.get("status") == "ok" or (stopping is not None and stopping.is_set()):
            break
    return Outcome(row, attempt)


class Executor(Protocol):
    """What the sweep needs of an executor: a context that owns its processes or connection; ``run``, which
    yields one :class:`Outcome` per task in the order the runs finish; and, callable from any thread at any
    time, ``stop`` (no new runs; returns a line saying what happens to the running ones, which the caller
    abandons after ``grace_s`` [s]) and ``abandon`` (end the running runs now, without results). After
    either, ``run`` ends once nothing runs any more."""

    description: str

    def __enter__(self) -> "Executor": ...

    def __exit__(self, *exc: object) -> None: ...

    def run(self, tasks: list[RunTask], *, retries: int, timeout_s: float | None) -> Iterator[Outcome]: ...

    def stop(self, grace_s: float) -> str: ...

    def abandon(self) -> None: ...


# --- local processes ------------------------------------------------------------------------------------------
class LocalExecutor:
    """``workers`` run processes on this machine; outcomes in the order runs finish."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise InputError(f"expected at least 1 worker, got {workers}", field="--workers")
        self.workers = workers
        self.description = f"{workers} local worker process(es)"
        self._processes = [RunProcess() for _ in range(workers)]
        self._stopping = threading.Event()
        self._running = 0
        self._lock = threading.Lock()

    def __enter__(self) -> "LocalExecutor":
        for process in self._processes:
            with contextlib.suppress(_Stopped):  # abandoned before it started
                process.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.abandon()

    def stop(self, grace_s: float) -> str:
        """Start no new run (nor retry); running runs go on (the caller abandons them after ``grace_s``)."""
        self._stopping.set()
        with self._lock:
            running = self._running
        return f"no new runs start; {running} running run(s) may finish within {grace_s:g} s"

    def abandon(self) -> None:
        """Kill every run process: running runs end without a result."""
        self._stopping.set()
        for process in self._processes:
            process.close()

    def run(self, tasks: list[RunTask], *, retries: int, timeout_s: float | None) -> Iterator[Outcome]:
        idle: queue.SimpleQueue[RunProcess] = queue.SimpleQueue()
        for process in self._processes:
            idle.put(process)

        def execute(task: RunTask) -> Outcome | None:
            process = idle.get()
            try:
                with self._lock:
                    if self._stopping.is_set():
                        return None
                    self._running += 1
                try:
                    return run_with_retries(process, task, retries=retries, timeout_s=timeout_s,
                                            stopping=self._stopping)
                finally:
                    with self._lock:
                        self._running -= 1
            except _Stopped:
                return None
            finally:
                idle.put(process)

        threads = concurrent.futures.ThreadPoolExecutor(max_workers=self.workers, thread_name_prefix="cosim-run")
        futures: list[concurrent.futures.Future[Outcome | None]] = []
        finished: set[str] = set()
        try:
            futures = [threads.submit(execute, task) for task in tasks]
            pending = set(futures)
            while pending:
                # waits of at most WAIT_POLL_S: the kernel may hand a SIGINT/SIGTERM to any thread, and
                # Python runs its handler only once the main thread (this one) is back in Python code
                done, pending = concurrent.futures.wait(pending, timeout=WAIT_POLL_S,
                                                        return_when=concurrent.futures.FIRST_COMPLETED)
                for future in [future for future in futures if future in done]:  # submission order
                    outcome = future.result()
                    if outcome is not None:
                        finished.add(outcome.row["key"])
                        yield outcome
        finally:  # interrupted: stop handing out runs, kill the children so waiting threads return
            self._stopping.set()
            if any(not future.done() for future in futures):
                self.abandon()
            threads.shutdown(wait=True, cancel_futures=True)
            for task in tasks:  # the processes are dead: nothing writes into an abandoned run's folder now
                if task.key not in finished and Path(task.folder).is_dir():
                    remove_leftovers(Path(task.folder))


# --- Dask distributed -----------------------------------------------------------------------------------------
_WORKER_PROCESSES: dict[int, RunProcess] = {}   # in a Dask worker: the run process of each worker thread
_WORKER_LOCK = threading.Lock()


def _close_worker_processes() -> None:
    with _WORKER_LOCK:
        for process in _WORKER_PROCESSES.values():
            process.close()
        _WORKER_PROCESSES.clear()


atexit.register(_close_worker_processes)


def dask_task(task: RunTask, *, retries: int, timeout_s: float | None) -> Outcome:
    """A Dask task: run ``task`` in the run process of the worker thread executing it."""
    with _WORKER_LOCK:
        alive = {thread.ident for thread in threading.enumerate()}
        for ident in [ident for ident in _WORKER_PROCESSES if ident not in alive]:  # retired worker threads
            _WORKER_PROCESSES.pop(ident).close()
        process = _WORKER_PROCESSES.setdefault(threading.get_ident(), RunProcess())
    return run_with_retries(process, task, retries=retries, timeout_s=timeout_s)


class DaskExecutor:
    """The runs as tasks of the Dask distributed cluster whose scheduler is at ``address``."""

    CONNECT_TIMEOUT_S = 30.0  # [s]

    def __init__(self, address: str) -> None:
        self.address = address
        self.description = f"Dask scheduler {address}"
        self._client: Any = None
        self._futures: list[Any] = []
        self._stopping = False

    def __enter__(self) -> "DaskExecutor":
        try:
            import distributed
        except ImportError:
            raise InputError("a Dask scheduler needs Dask distributed: pip install 'cosim[cluster]'",
                             field="--scheduler") from None
        try:
            self._client = distributed.Client(self.address, timeout=self.CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot reach a Dask scheduler at {self.address!r} ({exc})",
                             field="--scheduler") from None
        threads = sum(self._client.nthreads().values())
        self.description = f"Dask scheduler {self.address} ({threads} worker thread(s))"
        return self

    def __exit__(self, *exc: object) -> None:
        if self._client is not None:
            self._client.close()

    def stop(self, grace_s: float) -> str:
        """Cancel every run not finished (those executing in a worker thread finish there, see above)."""
        self.abandon()
        return ("the runs not yet finished are cancelled (those executing on a worker finish there and write "
                "their folders)")

    def abandon(self) -> None:
        self._stopping = True
        client, pending = self._client, [future for future in self._futures if not future.done()]
        if client is not None and pending:
            with contextlib.suppress(Exception):  # the connection may be gone already
                client.cancel(pending)

    def run(self, tasks: list[RunTask], *, retries: int, timeout_s: float | None) -> Iterator[Outcome]:
        import distributed

        # retries and timeout go through partial: Client.map has its own ``retries`` (for tasks that raise)
        work = functools.partial(dask_task, retries=retries, timeout_s=timeout_s)
        futures = self._client.map(work, tasks, pure=False, key=[f"cosim-run-{task.key}" for task in tasks])
        self._futures = futures
        task_of = {future.key: task for future, task in zip(futures, tasks)}
        if self._stopping:  # stopped while the tasks were being submitted
            self.abandon()
        try:
            for future in distributed.as_completed(futures, loop=self._client.loop):
                if future.cancelled():  # stopped: no result, and no failed row either
                    continue
                try:
                    outcome = future.result()
                except Exception as exc:  # the task itself was lost (e.g. its worker died repeatedly)
                    error = f"Dask task failed: {type(exc).__name__}: {exc}"
                    outcome = Outcome(failed_row(task_of[future.key], error), 1)
                yield outcome
        finally:
            self._client.cancel([future for future in futures if not future.done()])


def make_executor(workers: int, scheduler: str | None) -> Executor:
    """Dask when a scheduler address is given, else local worker processes."""
    return DaskExecutor(scheduler) if scheduler else LocalExecutor(workers)


__all__ = ["DaskExecutor", "Executor", "LocalExecutor", "Outcome", "RunProcess", "RunTask", "STOP_SIGNALS",
           "child_main", "dask_task", "failed_row", "make_executor", "remove_leftovers", "run_with_retries"]
