"""Where a long job's tasks run: one interface, a local and a Ray implementation (``--backend``).

    for task, result, error in run_tasks(fn, tasks, Backend("ray", workers=2)):
        ...  # as each task finishes; ``error`` is the traceback text of a task that raised

:class:`Executor` is the interface, as SB3's ``VecEnv`` is for ``DummyVecEnv`` and
``SubprocVecEnv``; :meth:`Backend.executor` gives its implementation:

- :class:`LocalExecutor` (``local``, the default): ``workers`` spawned processes, or the
  calling process itself with one worker or one task.
- :class:`RayExecutor` (``ray``): each task is a Ray task that declares ``cpus_per_task``
  CPUs. ``ray_address`` None starts a local Ray of ``workers x cpus_per_task`` CPUs;
  ``auto`` or ``ray://HOST:PORT`` joins a running cluster, whose CPUs then decide how many
  run at once. A Ray the caller already started is used as it is.

A task travels as a :class:`Task` (its position, the function, its argument, its progress
channel) and comes back as a :class:`Done` (the task's argument, its result, its error).

Results come back to the calling process, which writes them, so resuming and failure
listing work the same on both backends. A task that raises is yielded with its traceback
while the others go on. A task's files travel back with :func:`read_folder` and
:func:`write_folder`. Setting up a cluster: docs/cluster.md.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import queue as queue_module
import traceback
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from envcomplex.io import atomic_write_bytes

__all__ = [
    "BACKENDS",
    "Backend",
    "Done",
    "Executor",
    "LocalExecutor",
    "RayExecutor",
    "Task",
    "add_backend_arguments",
    "read_folder",
    "run_tasks",
    "write_folder",
]

BACKENDS = ("local", "ray")
_POLL_S = 0.5  # how often the driver looks at progress while it waits for a task [s]


@dataclass(frozen=True)
class Backend:
    """Where tasks run.

    Args:
        name: ``local`` or ``ray``.
        workers: local processes at a time; the CPUs of a local Ray it starts.
        cpus_per_task: CPUs a Ray task declares (torch threads it uses).
        ray_address: None (start a local Ray), ``auto`` or ``ray://HOST:PORT``.
    """

    name: str = "local"
    workers: int = 1
    cpus_per_task: int = 1
    ray_address: str | None = None

    def __post_init__(self) -> None:
        if self.name not in BACKENDS:
            raise ValueError(f"--backend must be one of {BACKENDS}, got {self.name!r}")
        for key, named in (("workers", "--workers"), ("cpus_per_task", "the CPUs of a task")):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{named} must be >= 1, got {value!r}")
        if self.ray_address is not None:
            if self.name != "ray":
                raise ValueError("--ray-address needs --backend ray")
            if not (self.ray_address == "auto" or self.ray_address.startswith("ray://")):
                raise ValueError(
                    f"--ray-address must be 'auto' or 'ray://HOST:PORT', got {self.ray_address!r}"
                )
        if self.name == "ray":
            try:
                import ray  # noqa: F401
            except ImportError:
                raise ValueError('--backend ray needs Ray: pip install -e ".[ray]"') from None

    def executor(self) -> Executor:
        """The implementation of :class:`Executor` this backend names."""
        return RayExecutor(self) if self.name == "ray" else LocalExecutor(self)


def add_backend_arguments(parser: Any) -> None:
    """Add ``--backend`` and ``--ray-address`` to an argparse parser."""
    parser.add_argument(
        "--backend",
        default="local",
        help="where tasks run: local (spawned processes) or ray (Ray tasks; docs/cluster.md)",
    )
    parser.add_argument(
        "--ray-address",
        default=None,
        help="with --backend ray: auto or ray://HOST:PORT joins a cluster "
        "(default: start a local Ray)",
    )


class Task(NamedTuple):
    """One task as an executor sends it to where it runs."""

    index: int  # its position among the tasks
    fn: Callable[..., Any]
    arg: Any
    channel: Any = None  # progress: ``channel.put(n)`` reaches the caller's ``progress(n)``


class Done(NamedTuple):
    """A finished task, as :func:`run_tasks` yields it."""

    task: Any  # the task's argument, as given
    result: Any  # None when it failed
    error: str | None  # the traceback text of a task that raised


class _Direct:
    """The progress channel of a task run in the calling process."""

    def __init__(self, progress: Callable[[int], None]) -> None:
        self._progress = progress

    def put(self, n: int) -> None:
        self._progress(n)


def _call(task: Task) -> tuple[int, Any, str | None]:
    """Run one task; an exception becomes its traceback text."""
    try:
        result = task.fn(task.arg) if task.channel is None else task.fn(task.arg, task.channel)
    except Exception:  # a failed task is reported; the others go on
        return task.index, None, traceback.format_exc()
    return task.index, result, None


class _RayChannel:
    """The progress channel of a Ray task: each ``put`` is sent to the caller's queue without
    waiting for it. A task blocked in ``ray.get`` (as ``Queue.put`` is) lends its CPUs back to
    Ray, which starts another task on them: more tasks at once than the CPUs they declare."""

    def __init__(self, queue: Any) -> None:
        self._queue = queue
        self._sent: Any = None  # the last put's reference

    def put(self, n: int) -> None:
        self._sent = self._queue.actor.put_nowait.remote(n)

    def flush(self) -> None:
        """Wait for the puts to reach the queue (an actor takes one caller's in order)."""
        if self._sent is not None:
            import ray

            ray.get(self._sent)


def _call_ray(task: Task) -> tuple[int, Any, str | None]:
    """:func:`_call` as a Ray task: its progress is in the queue before its result returns."""
    done = _call(task)
    if task.channel is not None:
        task.channel.flush()
    return done


def _drain(channel: Any, progress: Callable[[int], None] | None) -> None:
    if progress is None:
        return
    while True:
        try:
            progress(channel.get_nowait())
        except queue_module.Empty:  # Ray's queue raises a subclass of it
            return


class Executor(ABC):
    """Runs ``fn(arg)`` for every task and yields each :class:`Done` as it finishes."""

    def __init__(self, backend: Backend) -> None:
        self.backend = backend

    @abstractmethod
    def run(
        self, fn: Callable[..., Any], args: list[Any], progress: Callable[[int], None] | None
    ) -> Iterator[Done]:
        """Run ``fn`` on each of ``args`` (at least one); yield each as it finishes."""


class LocalExecutor(Executor):
    """``workers`` spawned processes, or this process with one worker or one task."""

    def run(self, fn, args, progress) -> Iterator[Done]:
        if self.backend.workers == 1 or len(args) == 1:
            channel = None if progress is None else _Direct(progress)
            for index, arg in enumerate(args):
                _, result, error = _call(Task(index, fn, arg, channel))
                yield Done(arg, result, error)
            return
        context = mp.get_context("spawn")
        with contextlib.ExitStack() as stack:
            channel = None
            if progress is not None:
                channel = stack.enter_context(context.Manager()).Queue()
            pool = stack.enter_context(context.Pool(min(self.backend.workers, len(args))))
            tasks = [Task(i, fn, arg, channel) for i, arg in enumerate(args)]
            done = pool.imap_unordered(_call, tasks)
            for _ in tasks:
                while True:
                    _drain(channel, progress)
                    try:
                        index, result, error = done.next(timeout=_POLL_S)
                        break
                    except mp.TimeoutError:
                        continue
                _drain(channel, progress)
                yield Done(args[index], result, error)
            pool.close()  # let the workers exit on their own (terminate leaks their semaphores)
            pool.join()


class RayExecutor(Executor):
    """Each task a Ray task declaring ``cpus_per_task`` CPUs, on a local Ray or a cluster."""

    def run(self, fn, args, progress) -> Iterator[Done]:
        import ray

        backend = self.backend
        started = not ray.is_initialized()
        if started:
            if backend.ray_address is None:
                ray.init(
                    num_cpus=backend.workers * backend.cpus_per_task,
                    include_dashboard=False,
                    log_to_driver=False,
                )
            else:
                ray.init(address=backend.ray_address, log_to_driver=False)
        pending: dict[Any, int] = {}
        try:
            channel = None
            if progress is not None:
                from ray.util.queue import Queue

                channel = Queue(actor_options={"num_cpus": 0})
            remote = ray.remote(num_cpus=backend.cpus_per_task, max_retries=0)(_call_ray)
            to_task = None if channel is None else _RayChannel(channel)
            pending = {remote.remote(Task(i, fn, a, to_task)): i for i, a in enumerate(args)}
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=_POLL_S)
                _drain(channel, progress)
                for ref in ready:
                    index = pending.pop(ref)
                    try:
                        _, result, error = ray.get(ref)
                    except Exception as e:  # the worker died (out of memory, a node lost)
                        result, error = None, f"{type(e).__name__}: {e}"
                    yield Done(args[index], result, error)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
            if started:
                ray.shutdown()


def run_tasks(
    fn: Callable[..., Any],
    tasks: Iterable[Any],
    backend: Backend,
    progress: Callable[[int], None] | None = None,
) -> Iterator[Done]:
    """Run ``fn(task)`` for every task on ``backend``; yield a :class:`Done` (``task,
    result, error``) as each finishes.

    ``fn`` must be a module-level function (it is pickled by name). With ``progress``,
    ``fn(task, channel)`` is called instead, and each ``channel.put(n)`` in a task reaches
    ``progress(n)`` in the calling process.

    Args:
        fn: the work of one task; its result must pickle.
        tasks: the tasks (each must pickle).
        backend: where they run.
        progress: called with what tasks put on their channel.
    """
    tasks = list(tasks)
    if tasks:
        yield from backend.executor().run(fn, tasks, progress)


def read_folder(folder: str | Path) -> dict[str, bytes]:
    """Every file under ``folder``, by its path relative to it (``/``-separated)."""
    root = Path(folder)
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def write_folder(folder: str | Path, files: dict[str, bytes], last: str | None = None) -> None:
    """Write ``files`` (as :func:`read_folder` gives them) under ``folder``, each
    atomically; ``last``, one of them, after all the others (a resume marker)."""
    root = Path(folder)
    for name in sorted(files, key=lambda n: n == last):
        atomic_write_bytes(root / name, files[name])
