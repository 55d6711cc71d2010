"""Where a stage's independent tasks run: local processes or a Dask distributed cluster.

``executor.backend: processes`` (the default) is what the stages always did: a
``multiprocessing`` pool of spawned processes, or the stage's own process when its
workers param is 1. ``dask`` hands the same tasks to a Dask cluster (``distributed``):
a local one started in the stage (``executor.address: null``, ``executor.workers``
processes of one thread each) or a running one at ``executor.address``. No scheduler of
our own: Dask places, runs and retries the tasks.

Outputs do not depend on the backend or the worker count: every task is a pure function
of what it is handed (params and paths; no global state), and :meth:`Executor.map` yields
the results in task order (or in completion order, for callers that merge by key). A
stage's own workers param (``sim.workers``, ``images.workers``; the variant stages use both)
bounds how many of its tasks run at once on either backend; ``executor.workers`` is only
the size of the local Dask cluster.

Tasks read their inputs and write into the stage's temporary output directory
themselves, so a cluster's workers must see the stage's files at the same paths (a
shared filesystem; the stages name them relative to the repository, so a worker runs in
that directory too) and import the same ``streetloc`` source: :meth:`Executor.check_shared`
probes every worker at the start and stops the stage with one line naming
``executor.address`` otherwise. A worker lost mid-task (killed, out of memory) has its
tasks re-run elsewhere by Dask (``distributed.scheduler.allowed-failures`` times); a task
must therefore start afresh whatever an earlier try left. If it keeps failing, the stage
fails and its atomic outputs (:func:`streetloc.core.io.atomic_dir`) are left as they were.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import logging
import multiprocessing as mp
import uuid
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

from tqdm import tqdm

import streetloc
from streetloc.config.params import ExecutorParams, ParamsError

T = TypeVar("T")
R = TypeVar("R")

# Seconds to wait for a scheduler to answer, and for a started or running cluster's workers.
CONNECT_TIMEOUT_S = 5.0


class ExecutorError(ParamsError):
    """The cluster of ``executor.address`` cannot run the stage: it does not answer, or its
    workers do not share the stage's files or code. One line, exit code 2 (streetloc.core.entry)."""


def source_digest() -> str:
    """SHA-256 of the imported ``streetloc`` package's ``.py`` files (names and bytes)."""
    root = Path(streetloc.__file__).parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _probe(token_path: str) -> tuple[str, str | None]:
    """On a worker: its ``streetloc`` source digest and the token it reads (None: cannot)."""
    try:
        token: str | None = Path(token_path).read_text()
    except OSError:
        token = None
    return source_digest(), token


def _run_batch(fn: Callable[[T], R], initializer: Callable[[], None] | None, batch: list[T]) -> list[R]:
    """One Dask task: ``initializer`` (idempotent; a pool runs it once per process) then ``fn``
    over the batch."""
    if initializer is not None:
        initializer()
    return [fn(task) for task in batch]


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:300]


class Executor:
    """Runs a stage's tasks on the backend of ``executor.*``; open it with :func:`open_executor`."""

    def __init__(self, params: ExecutorParams, client: Any = None) -> None:
        self.params = params
        self.client = client  # a distributed.Client for the dask backend

    @property
    def where(self) -> str:
        return self.params.address or f"the local cluster of {self.params.workers} workers"

    def check_shared(self, directory: Path) -> None:
        """Stop unless every worker reads ``directory`` (where the tasks write) and imports the
        same ``streetloc`` source as this process; nothing to check for local processes."""
        if self.client is None:
            return
        token = uuid.uuid4().hex
        probe = Path(directory) / f".executor-probe-{token}"  # as the tasks name it: maybe relative
        probe.write_text(token)
        try:
            answers = self.client.run(_probe, str(probe))
        except Exception as exc:  # the worker cannot unpickle or run streetloc's code
            raise ExecutorError(f"executor.address: the workers of {self.where} cannot run streetloc's "
                                f"code ({_one_line(exc)}); they must import the same source") from None
        finally:
            probe.unlink(missing_ok=True)
        if not answers:
            raise ExecutorError(f"executor.address: {self.where} has no workers")
        here = source_digest()
        for worker, (digest, seen) in sorted(answers.items()):
            if seen != token:
                raise ExecutorError(f"executor.address: worker {worker} of {self.where} cannot read "
                                    f"{probe.parent}: workers must see the stage's files at the same paths "
                                    f"and run in its working directory ({Path.cwd()}): a shared filesystem")
            if digest != here:
                raise ExecutorError(f"executor.address: worker {worker} of {self.where} imports another "
                                    f"streetloc source (sha256 {digest[:12]}, here {here[:12]} from "
                                    f"{Path(streetloc.__file__).parent})")

    def map(self, fn: Callable[[T], R], tasks: Sequence[T], workers: int, desc: str, unit: str = "task",
            chunksize: int = 1, initializer: Callable[[], None] | None = None, ordered: bool = True
            ) -> Iterator[R]:
        """``fn`` over ``tasks``, at most ``workers`` at once (chunks of ``chunksize``), with a
        progress bar; results in task order, or as they finish if not ``ordered``.

        processes: ``workers`` ≤ 1 runs them here, one after another (no initializer);
        otherwise a spawned pool of ``min(workers, len(tasks))`` processes, each run through
        ``initializer`` once. dask: the tasks' chunks are submitted to the cluster, ``workers``
        at a time, ``initializer`` run before each chunk. ``fn`` must be importable by name
        (a module-level function) and, like the tasks, picklable."""
        tasks = list(tasks)
        with tqdm(total=len(tasks), desc=desc, unit=unit, disable=None) as bar:
            for result in self._results(fn, tasks, workers, chunksize, initializer, ordered):
                bar.update()
                yield result

    def _results(self, fn: Callable[[T], R], tasks: list[T], workers: int, chunksize: int,
                 initializer: Callable[[], None] | None, ordered: bool) -> Iterator[R]:
        if self.client is not None:
            yield from self._dask_results(fn, tasks, workers, chunksize, initializer, ordered)
        elif min(workers, len(tasks)) <= 1:
            yield from map(fn, tasks)
        else:  # leaving the pool's context terminates it, on success or error alike
            with mp.get_context("spawn").Pool(min(workers, len(tasks)), initializer=initializer) as pool:
                run = pool.imap if ordered else pool.imap_unordered
                yield from run(fn, tasks, chunksize)

    def _dask_results(self, fn: Callable[[T], R], tasks: list[T], workers: int, chunksize: int,
                      initializer: Callable[[], None] | None, ordered: bool) -> Iterator[R]:
        from distributed import as_completed

        chunks = [tasks[i:i + chunksize] for i in range(0, len(tasks), chunksize)]
        todo = iter(enumerate(chunks))
        running: dict[Any, int] = {}
        finished: dict[int, list[R]] = {}
        next_out = 0
        window = as_completed()

        def submit(n: int) -> None:
            for i, chunk in itertools.islice(todo, n):
                future = self.client.submit(_run_batch, fn, initializer, chunk, pure=False)
                running[future] = i
                window.add(future)

        try:
            submit(max(1, workers))
            for future in window:
                i = running.pop(future)
                result = future.result()  # a task's error (or KilledWorker) is raised here
                submit(1)
                if not ordered:
                    yield from result
                    continue
                finished[i] = result
                while next_out in finished:
                    yield from finished.pop(next_out)
                    next_out += 1
        finally:
            if running:
                self.client.cancel(list(running))


@contextlib.contextmanager
def open_executor(params: ExecutorParams | None = None) -> Iterator[Executor]:
    """The executor of ``params`` (None: local processes), its cluster connected (or started)
    for the duration; an address that does not answer raises :class:`ExecutorError` before
    anything is written."""
    params = params or ExecutorParams()
    if params.backend == "processes":
        yield Executor(params)
        return
    from distributed import Client, LocalCluster

    # Dask's nannies set OMP_NUM_THREADS, MKL_NUM_THREADS and OPENBLAS_NUM_THREADS to 1 before a
    # worker starts (distributed.nanny.pre-spawn-environ), the values streetloc/__init__.py pins:
    # kept, since a worker may load numpy before it imports streetloc.
    with contextlib.ExitStack() as stack:
        if params.address is None:
            cluster = stack.enter_context(LocalCluster(
                n_workers=params.workers, threads_per_worker=1, processes=True, dashboard_address=None,
                silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(params.address, timeout=CONNECT_TIMEOUT_S))
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                raise ExecutorError(f"executor.address: got {params.address!r}, no Dask scheduler answered "
                                    f"within {CONNECT_TIMEOUT_S:g} s ({_one_line(exc)})") from None
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
        except TimeoutError:
            raise ExecutorError(f"executor.address: {params.address or 'the local cluster'} has no "
                                f"workers after {CONNECT_TIMEOUT_S:g} s") from None
        yield Executor(params, client)
