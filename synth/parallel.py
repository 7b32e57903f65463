"""Parallel execution shared by every batch computation of synth: the Metzler grid and search,
and the region-of-attraction sweeps.

How a computation runs is one object, :class:`Execution` (``jobs``, ``backend``, ``scheduler``,
``progress``, ``oversubscribe``), never a keyword of the maths: ``lm_h2``, ``solve_grid``,
``search_metzler``, ``network_h2`` and the sweeps take the problem's arguments and one
``execution=`` (an :class:`Execution`, or ``None``).  The options of a run are, in this order:

* the ``execution=`` of the call (the whole object: it replaces the enclosing block's);
* else those of the enclosing ``with execution(...)`` block (:func:`execution`, as
  ``joblib.parallel_config`` sets joblib's), which reach every batch inside it, through
  functions that do not know of them: a method's ``solve`` and ``verify`` run inside the block
  :func:`synth.pipeline.solve_spec` and :func:`synth.verify.verify_artifact` open;
* else ``Execution()``: automatic workers, ``"loky"``, progress for long runs.

``with execution(scheduler="tcp://host:8786"): solve_spec(spec)`` runs every grid, search and
sweep of the design on that existing cluster; ``solve_grid(data, grid,
execution=Execution(jobs=1))`` runs one grid in this process.

One meaning of ``jobs`` everywhere (the ``--jobs`` of every command and ``Execution.jobs``):

* ``None``: automatic, up to every available core (:func:`available_cores`); a caller
  that knows its work is small may stay in this process (``small=True``);
* ``-1``: every available core;
* ``n >= 1``: ``n`` workers (never more than there are tasks, nor than the available
  cores: more processes than cores only share them, and each one starts, imports and
  compiles on its own; an :class:`OversubscriptionWarning` says so.  ``oversubscribe=True``
  starts them anyway, with the warning; a dask cluster's size is its own).

Work is split into chunks (:func:`split`, several per worker, so the load balances and a
progress line moves), and the chunks run in this process (one worker) or with joblib
(``"loky"``, ``"multiprocessing"``, ``"threading"``) or on a ``dask.distributed`` cluster
(``"dask"``; imported lazily, ``pip install 'synth[distributed]'``).
"""

from __future__ import annotations

import contextvars
import dataclasses
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager, nullcontext
from typing import Any, TextIO

import numpy as np

from synth.errors import ArgumentError

#: Joblib backends accepted besides ``"dask"``.
BACKENDS = ("loky", "multiprocessing", "threading", "dask")
#: Chunks per worker: more than one balances the load and feeds the progress line.
CHUNKS_PER_JOB = 4
#: Seconds between two updates of a progress line on a terminal.
PROGRESS_INTERVAL = 0.2
#: Seconds between two progress lines when stderr is not a terminal (a log, a pipe).
LOG_INTERVAL = 5.0
#: Seconds to wait for a dask scheduler given by address before giving up.
SCHEDULER_TIMEOUT = 10.0

# The options set by :func:`execution` for the runs inside it.
_EXECUTION: contextvars.ContextVar[Execution | None] = contextvars.ContextVar("synth_execution", default=None)


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the platform tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - platforms without affinity
        return max(1, os.cpu_count() or 1)


def check_jobs(jobs: Any) -> int | None:
    """Validate a ``jobs`` value (module docstring) without resolving it.

    Raises
    ------
    ArgumentError
        Unless ``jobs`` is ``None``, ``-1`` or an integer ``>= 1``.
    """
    if jobs is None:
        return None
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or (jobs < 1 and jobs != -1):
        raise ArgumentError(f"expected a number of workers >= 1, -1 for every core or None for "
                            f"automatic, found {jobs!r}", argument="jobs")
    return int(jobs)


class OversubscriptionWarning(UserWarning):
    """More workers were asked for than there are cores (:func:`resolve_jobs`)."""


def resolve_jobs(jobs: int | None, *, tasks: int | None = None, small: bool = False,
                 oversubscribe: bool = False, backend: str | None = None) -> int:
    """The number of workers to start for ``jobs`` (module docstring).

    Parameters
    ----------
    jobs : int or None
    tasks : int, optional
        Independent pieces of work: never more workers than that.
    small : bool
        The caller estimates that starting workers would cost more than it saves: with
        ``jobs=None`` the work stays in this process.
    oversubscribe : bool
        Start ``jobs`` workers even beyond the available cores (with a warning).
    backend : str, optional
        ``"dask"``: the workers are a cluster's, whose cores this machine does not know (no cap).
    """
    jobs = check_jobs(jobs)
    cores = available_cores()
    if jobs is None:
        n = 1 if small else cores
    elif jobs == -1:
        n = cores
    else:
        n = jobs
        if n > cores and backend != "dask" and (tasks is None or tasks > cores):
            import warnings

            if oversubscribe:
                warnings.warn(f"{n} workers on {cores} available core{'s' * (cores != 1)}: they share the cores, "
                              "and each starts, imports and compiles on its own", OversubscriptionWarning, stacklevel=2)
            else:
                warnings.warn(f"{n} workers asked for, {cores} core{'s' * (cores != 1)} available: using {cores} "
                              "(more would only share the cores, each starting, importing and compiling on its own)",
                              OversubscriptionWarning, stacklevel=2)
                n = cores
    if tasks is not None:
        n = min(n, max(1, int(tasks)))
    return max(1, n)


@dataclasses.dataclass(frozen=True)
class Execution:
    """How batch computations run (module docstring); validated on construction.

    Parameters
    ----------
    jobs : int or None
        Workers: ``None`` automatic, ``-1`` every core, ``n >= 1`` (:func:`check_jobs`).
    backend : {"loky", "multiprocessing", "threading", "dask"} or None
        ``None``: ``"dask"`` when a ``scheduler`` is given, else ``"loky"`` (the attribute is
        always the name).
    scheduler : str or None
        Address of an existing ``dask.distributed`` scheduler (``backend="dask"``); without
        it a dask run starts a temporary local cluster of ``jobs`` workers.
    progress : bool or None
        A progress line on stderr; ``None``: for runs expected to be long.
    oversubscribe : bool
        Start ``jobs`` workers even beyond the available cores (:func:`resolve_jobs`).

    Raises
    ------
    ArgumentError
        A bad field, naming it (``jobs``, ``backend``, ``scheduler``, ``progress``,
        ``oversubscribe``).
    """

    jobs: int | None = None
    backend: str | None = None
    scheduler: str | None = None
    progress: bool | None = None
    oversubscribe: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "jobs", check_jobs(self.jobs))
        if self.scheduler is not None and not isinstance(self.scheduler, str):
            raise ArgumentError(f"expected a scheduler address (a string) or None, found {self.scheduler!r}",
                                argument="scheduler")
        backend = self.backend
        if backend is None:
            backend = "dask" if self.scheduler is not None else "loky"
        object.__setattr__(self, "backend", check_backend(backend, self.scheduler))
        for name in ("progress", "oversubscribe"):
            value = getattr(self, name)
            if not (isinstance(value, (bool, np.bool_)) or (name == "progress" and value is None)):
                wanted = "True, False or None" if name == "progress" else "True or False"
                raise ArgumentError(f"expected {wanted}, found {value!r}", argument=name)
            if value is not None:
                object.__setattr__(self, name, bool(value))

    def workers(self, *, tasks: int | None = None, small: bool = False) -> int:
        """Workers to start for ``tasks`` independent pieces of work (:func:`resolve_jobs`; capped at
        the available cores for every backend, as the grid, the search and the sweeps always were)."""
        return resolve_jobs(self.jobs, tasks=tasks, small=small, oversubscribe=self.oversubscribe)

    def shows_progress(self, *, long: bool) -> bool:
        """``progress`` if given, else whether the work is expected to be long."""
        return want_progress(self.progress, long=long)


_FIELDS = tuple(f.name for f in dataclasses.fields(Execution))


def current(execution: Execution | None = None) -> Execution:
    """The options of a run: ``execution`` if given, else the enclosing :func:`execution`
    block's, else :data:`DEFAULT` (module docstring).

    Raises
    ------
    ArgumentError
        ``execution`` is neither ``None`` nor an :class:`Execution`.
    """
    if execution is None:
        return _EXECUTION.get() or DEFAULT
    if not isinstance(execution, Execution):
        raise ArgumentError(f"expected a synth.parallel.Execution or None, found {type(execution).__name__}",
                            argument="execution")
    return execution


@contextmanager
def execution(options: Execution | None = None, /, **fields: Any) -> Iterator[Execution]:
    """Run every parallel computation inside with these options (module docstring).

    ``with execution(Execution(jobs=2, progress=False)):`` sets them; ``with
    execution(backend="threading"):`` changes the given fields of the enclosing block's
    (a ``scheduler`` without a ``backend`` means ``"dask"``).  Yields the options in force.

    Raises
    ------
    ArgumentError
        Both an :class:`Execution` and fields, an unknown field, or a bad value (naming the field).
    """
    if options is not None:
        if fields:
            raise ArgumentError("expected an Execution or its fields, not both", argument="options")
        options = current(options)
    else:
        unknown = sorted(set(fields) - set(_FIELDS))
        if unknown:
            raise ArgumentError(f"expected fields of Execution ({', '.join(_FIELDS)}), found {', '.join(unknown)}",
                                argument=unknown[0])
        if "scheduler" in fields and "backend" not in fields:
            fields["backend"] = None
        options = dataclasses.replace(current(), **fields)
    token = _EXECUTION.set(options)
    try:
        yield options
    finally:
        _EXECUTION.reset(token)


def check_backend(backend: str, scheduler: str | None = None) -> str:
    """Validate a backend name and the scheduler address that goes with ``"dask"``."""
    if backend not in BACKENDS:
        raise ArgumentError(f"expected one of {', '.join(BACKENDS)}, found {backend!r}", argument="backend")
    if scheduler is not None and backend != "dask":
        raise ArgumentError("a scheduler address is only used with backend='dask'", argument="scheduler")
    return backend


#: The options of a run given none (module docstring).
DEFAULT = Execution()


#: Large parallel batches are cut into at least this many chunks (each at most 2 % of the work,
#: so that the progress line, which moves when a chunk returns, moves every 2 %: a 40 401-point
#: SDP grid on 2 workers in 8 chunks printed its first line at 12 % after 63 s, then every 25 %) ...
PROGRESS_CHUNKS = 50
#: ... as long as a chunk keeps at least this many items (the per-chunk start-up stays small).
MIN_CHUNK = 50


def split(count: int, jobs: int, *, chunks_per_job: int = CHUNKS_PER_JOB) -> list[np.ndarray]:
    """Indices ``0..count-1`` in contiguous chunks: one chunk for one worker, else about
    ``chunks_per_job`` per worker, and for a large batch at least :data:`PROGRESS_CHUNKS`
    chunks of at least :data:`MIN_CHUNK` items."""
    n = 1 if jobs <= 1 else min(count, max(jobs * chunks_per_job, min(PROGRESS_CHUNKS, count // MIN_CHUNK)))
    return [c for c in np.array_split(np.arange(count), max(n, 1)) if c.size]


class Progress:
    """A progress report on stderr for a batch of ``total`` items.

    On a terminal, one line redrawn with a carriage return; elsewhere (a log file, a
    pipe) a new line every ``interval`` seconds once the run has lasted that long, so a
    long run is never silent and a short one leaves no trace.

    Parameters
    ----------
    total : int
    enabled : bool
    label : str
        What is counted, e.g. ``"lm-h2 grid"``.
    unit : str
        The items' name in the line (``"points"``, ``"runs"``).
    stream : text stream, optional
        Default ``sys.stderr``.
    interval : float, optional
        Seconds between two lines; default :data:`PROGRESS_INTERVAL` on a terminal,
        :data:`LOG_INTERVAL` elsewhere.
    """

    def __init__(self, total: int, enabled: bool, *, label: str = "", unit: str = "points",
                 stream: TextIO | None = None, interval: float | None = None):
        self.total = total
        self.enabled = enabled
        self.label = label
        self.unit = unit
        self.stream = stream or sys.stderr
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self.interval = interval if interval is not None else (PROGRESS_INTERVAL if self.tty else LOG_INTERVAL)
        self.done = 0
        self.t0 = time.perf_counter()
        self._last = self.t0
        self._drawn = False

    def advance(self, k: int = 1) -> None:
        """Count ``k`` more items done; redraw when the interval has passed."""
        self.done += k
        if not self.enabled:
            return
        now = time.perf_counter()
        finished = self.done >= self.total
        if now - self._last < self.interval and not (finished and (self.tty or self._drawn)):
            return
        self._last = now
        self._write(now)

    def _write(self, now: float) -> None:
        pct = 100.0 * self.done / max(self.total, 1)
        elapsed = now - self.t0
        eta = ""
        if 0 < self.done < self.total:
            eta = f", about {elapsed * (self.total - self.done) / self.done:.0f} s left"
        text = f"{self.label}: {self.done}/{self.total} {self.unit} ({pct:3.0f}%) {elapsed:6.1f} s{eta}"
        self.stream.write(f"\r{text}   " if self.tty else text + "\n")
        self._drawn = True
        self.stream.flush()

    def close(self) -> None:
        """End the line on a terminal."""
        if self.enabled and self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()


def want_progress(progress: bool | None, *, long: bool) -> bool:
    """``progress`` if given, else: on when the work is expected to be long."""
    if progress is not None:
        return bool(progress)
    return bool(long)


@contextmanager
def dask_client(scheduler: str | None, jobs: int) -> Iterator[Any]:
    """A ``dask.distributed`` client: at ``scheduler``, or a temporary local cluster of
    ``jobs`` single-threaded worker processes.

    joblib's dask backend needs a ``Client`` to exist before
    ``parallel_config(backend="dask")``.
    """
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ArgumentError("backend 'dask' needs the optional dependency dask[distributed] "
                            "(pip install 'synth[distributed]')", argument="backend") from None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ArgumentError(f"could not connect to the dask scheduler at {scheduler!r} within "
                                f"{SCHEDULER_TIMEOUT:g} s ({type(exc).__name__}: {exc})",
                                argument="scheduler") from None
        cluster = None
    else:
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def check_scheduler(scheduler: str) -> None:
    """Connect to the dask scheduler at ``scheduler`` once (a bad address fails here, in seconds, not
    in the middle of a design).

    Raises
    ------
    ArgumentError
        dask is not installed, or no scheduler answers at ``scheduler`` within
        :data:`SCHEDULER_TIMEOUT` seconds.
    """
    with dask_client(scheduler, 1):
        pass


def run_tasks(func: Callable[..., Any], tasks: Sequence[tuple], *, jobs: int, backend: str | None = None,
              scheduler: str | None = None, on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
    """Run ``func(*tasks[k])`` for every ``k`` and return the results in task order.

    Parameters
    ----------
    func : callable
        Importable at module level (it is pickled by reference for worker processes).
    tasks : sequence of tuple
        Positional arguments of each call.
    jobs : int
        Workers (already resolved, :func:`resolve_jobs`); ``1`` runs in this process
        without joblib.
    backend, scheduler : see :class:`Execution` (``None``: those of :func:`current`).
    on_result : callable, optional
        Called with ``(k, result)`` as each task finishes (in completion order).
    """
    if backend is None:
        ex = current()
        backend, scheduler = ex.backend, ex.scheduler if scheduler is None else scheduler
    check_backend(backend, scheduler)
    results: list[Any] = [None] * len(tasks)
    if jobs <= 1 and backend != "dask":
        for k, args in enumerate(tasks):
            results[k] = func(*args)
            if on_result is not None:
                on_result(k, results[k])
        return results
    import joblib

    ctx = dask_client(scheduler, jobs) if backend == "dask" else nullcontext()
    # dask workers belong to their cluster (possibly on other machines), not to this process;
    # process workers watch this one from their start (and from their first task, as a fallback)
    parent = None if backend in ("dask", "threading") else os.getpid()
    extra = {"initializer": _watch_parent, "initargs": (parent,)} if backend == "loky" and _pool_options() else {}
    calls = (joblib.delayed(_indexed)(func, k, args, parent) for k, args in enumerate(tasks))
    with ctx, joblib.parallel_config(backend=backend, n_jobs=jobs, **extra):
        for k, r in joblib.Parallel(return_as="generator_unordered")(calls):
            results[k] = r
            if on_result is not None:
                on_result(k, r)
    return results


def _pool_options() -> bool:
    """Whether this joblib passes pool options (an initializer) through ``parallel_config``:
    joblib >= 1.5 does; with older ones the watch starts from the first task only."""
    import joblib

    major, minor = (int(x) for x in joblib.__version__.split(".")[:2])
    return (major, minor) >= (1, 5)


def _indexed(func: Callable[..., Any], k: int, args: tuple, parent: int | None) -> tuple[int, Any]:
    if parent is not None:
        _watch_parent(parent)
    return k, func(*args)


#: Seconds between two checks of a worker that its parent is alive.
WATCH_INTERVAL = 1.0
_WATCHED: list[int] = []


def _watch_parent(parent: int) -> None:
    """In a worker process: exit as soon as the process that started the work is gone.

    A parent killed by SIGKILL cannot stop its workers; without this they would compute on,
    re-parented, for the rest of their tasks.  A daemon thread polls (every
    :data:`WATCH_INTERVAL` s) whether ``parent`` is still alive (not a zombie) and, when it
    started this worker itself, still this process's parent, and ends the worker with
    ``os._exit`` otherwise; a worker that starts after its parent died exits at once.  Started
    once per process (from the pool's initializer, and again harmlessly from each task); a no-op
    in the parent itself.
    """
    if _WATCHED or os.getpid() == parent:
        return
    import threading

    _WATCHED.append(parent)
    direct = os.getppid() == parent

    def gone() -> bool:
        return not _alive(parent) or (direct and os.getppid() != parent)

    if gone():
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(WATCH_INTERVAL)
            if gone():
                os._exit(1)

    threading.Thread(target=watch, name="synth-parent-watch", daemon=True).start()


def _alive(pid: int) -> bool:
    """``pid`` exists and is not a zombie (a killed parent not yet reaped)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # a reused pid of another user's process: not our parent
        return False
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True
