"""Making a set: resumable, in one process, in local worker processes, or on a Dask cluster.

:func:`generate` is the one entry point. It takes the output folder's lock, checks or writes
its header, finds the samples still to make (every file of every recorded sample is
checked against its sha256, see :mod:`eri3d.dataset.layout`), has them made by
:func:`produce_sample` -- in this process, in ``workers`` spawned processes, or as tasks of
a Dask ``client`` -- appends each record to the manifest as it arrives, and finally
rewrites the manifest sorted and writes the dataset card.

Every sample's bytes depend only on ``(config, master seed, index)``, so the set is the
same whichever worker makes which sample, in whichever order.

One OpenGL (EGL) context per process: a local worker renders in its main thread; on a Dask
worker every sample is rendered on one dedicated thread of the worker process (EGL
contexts are bound to a thread), so several worker threads only queue behind it. Run
Dask workers with one thread each (``--nthreads 1``) for throughput. Worker processes
(local or Dask) render and warp on one thread each -- the processes are the parallelism --
unless ``LP_NUM_THREADS`` / ``NUMBA_NUM_THREADS`` are set in their environment; results
do not depend on it. The output folder must be the same path on the client and on every
worker (a shared file system).
"""

from __future__ import annotations

import concurrent.futures
import functools
import multiprocessing
import os
import re
import resource
import shutil
import sys
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from . import layout
from .config import resolve_config
from .sample import draw_parameters, render_sample, sample_seed

__all__ = ["generate", "produce_sample", "RunReport"]

ProgressFn = Callable[[int, int], None]
"""``progress(done, total)``, called once before work starts and after every sample."""


@dataclass
class RunReport:
    """What a :func:`generate` call did: ``made`` samples this run (``kept`` were already
    complete), in ``seconds``; ``peak_rss_mb`` maps each worker process id to its peak
    resident memory (MB) as it reported it; ``sample_seconds`` / ``sample_cpu_seconds``
    are the wall and CPU times of each sample made, in completion order; ``removed`` the
    entries that were not part of the set (relative paths: files left in sample folders,
    temporaries of an older version), removed so that the set verifies."""

    out: Path
    n: int
    made: int
    kept: int
    seconds: float
    removed: list[str] = field(default_factory=list)
    peak_rss_mb: dict[int, float] = field(default_factory=dict)
    sample_seconds: list[float] = field(default_factory=list)
    sample_cpu_seconds: list[float] = field(default_factory=list)


# --- one sample, in whatever process runs it ------------------------------------------------


def produce_sample(out: str, config: dict, master_seed: int, index: int) -> tuple[dict, dict]:
    """Make sample ``index``: draw its parameters, render, map, write its folder
    crash-safely. Returns ``(manifest record, stats)``, stats ``{"pid", "peak_rss_mb",
    "seconds", "cpu_seconds"}`` (CPU time of the whole process, all threads; not part of the
    dataset)."""
    start, cpu = time.perf_counter(), time.process_time()
    seed = sample_seed(master_seed, index)
    params = draw_parameters(config, seed)
    try:
        arrays = render_sample(params)
    except InputError as exc:
        raise InputError(f"sample {index:06d} (seed {seed}): {exc}") from None
    files = layout.sample_files(arrays, params, png=config["png"], compress=config["npz_compression"] == "deflate")
    entries = layout.write_sample(Path(out), index, files)
    record = layout.make_record(index, seed, params, entries)
    stats = {"pid": os.getpid(), "peak_rss_mb": _peak_rss_mb(), "seconds": time.perf_counter() - start}
    return record, stats | {"cpu_seconds": time.process_time() - cpu}


def _peak_rss_mb() -> float:
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / (1024 * 1024) if sys.platform == "darwin" else kb / 1024  # bytes on macOS, KiB on Linux


# --- the run ------------------------------------------------------------------------------


def generate(
    out,
    n: int,
    seed: int,
    config: dict,
    *,
    workers: int = 1,
    client=None,
    progress: ProgressFn | None = None,
) -> RunReport:
    """Make (or complete) the set of ``n`` samples of ``config`` (a dict of config keys, see
    :func:`eri3d.dataset.config.resolve_config`) with master ``seed`` in folder ``out``.

    Parameters
    ----------
    workers : int
        Local processes (``1``: this process; more: a ``spawn`` pool, one EGL context each).
    client : distributed.Client, optional
        Submit the samples to this Dask cluster instead (``workers`` is then ignored).
    progress : callable, optional
        ``progress(done, total)``.

    Raises
    ------
    InputError
        Bad ``n``/``seed``/``workers``; ``out`` is not a folder, holds something else than a
        dataset, holds a dataset of another seed, config or generator, or is being written
        by another run.
    """
    _check_int("n", n, 1, layout.MAX_N)
    _check_int("seed", seed, 0)
    _check_int("workers", workers, 1)
    config = resolve_config(config)  # idempotent on a resolved config; checks a hand-made one
    start = time.perf_counter()
    root = Path(out).resolve()
    report = RunReport(root, n, 0, 0, 0.0)
    with _locked(root) as lock:
        try:
            _run(root, n, seed, config, workers, client, progress, report)
        except BaseException:
            if lock.created and report.made == 0:  # a failed first run leaves no folder behind
                shutil.rmtree(root, ignore_errors=True)  # still holding the lock: no other run is in it
            raise
    report.seconds = time.perf_counter() - start
    return report


def _run(root: Path, n: int, seed: int, config: dict, workers: int, client, progress, report: RunReport) -> None:
    """The run itself, under the folder's lock (:func:`generate`)."""
    _prepare(root, n, seed, config)
    records, todo = _plan(root, n, seed, config, report.removed)
    report.kept = n - len(todo)
    if progress:
        progress(n - len(todo), n)

    def done(record: dict, stats: dict) -> None:
        layout.append_record(root, record)
        records[record["index"]] = record
        report.made += 1
        pid = stats["pid"]
        report.peak_rss_mb[pid] = max(report.peak_rss_mb.get(pid, 0.0), stats["peak_rss_mb"])
        report.sample_seconds.append(stats["seconds"])
        report.sample_cpu_seconds.append(stats["cpu_seconds"])
        if progress:
            progress(len(records), n)

    task = functools.partial(produce_sample, str(root), config, seed)
    if todo and client is not None:
        _run_dask(client, str(root), config, seed, todo, done)
    elif todo and workers > 1:
        _run_pool(task, todo, workers, done)
    else:
        for index in todo:
            done(*task(index))
    layout.rewrite_manifest(root, records)
    from .card import write_card

    write_card(root, layout.read_header(root), records)
    shutil.rmtree(root / layout.TMP, ignore_errors=True)


def _check_int(name: str, value, minimum: int, maximum: int | None = None) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum or (maximum and value > maximum):
        expected = f"an integer in {minimum}..{maximum}" if maximum else f"an integer >= {minimum}"
        raise InputError(f"{name}: {value!r}; expected {expected}")


class _locked:
    """Hold ``root/.lock`` (``flock``) for the duration of a run; released by the kernel if
    the process dies."""

    def __init__(self, root: Path):
        self.root = root

    def __enter__(self):
        import fcntl

        if self.root.exists() and not self.root.is_dir():
            raise InputError(f"{self.root}: exists and is not a folder; expected a dataset folder")
        try:
            try:
                self.root.mkdir(parents=True)
                self.created = True  # made here: nothing but this run's files can be in it while it holds the lock
            except FileExistsError:
                self.created = False
            self.fd = os.open(self.root / layout.LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise InputError(f"{self.root}: cannot create or write the dataset folder ({exc.strerror})") from None
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            raise InputError(f"{self.root}: another eri3d dataset run is writing this folder") from None
        return self

    def __exit__(self, *exc):
        os.close(self.fd)  # closing releases the flock


def _prepare(root: Path, n: int, seed: int, config: dict) -> None:
    """Check the folder holds this set (or nothing yet) and write its header and schema."""
    head = layout.read_header(root)
    if head is None:
        others = sorted(p.name for p in root.iterdir() if p.name not in (layout.LOCK, layout.TMP))
        if others:
            raise InputError(
                f"{root}: holds {', '.join(others[:5])}{' ...' if len(others) > 5 else ''} but no "
                f"{layout.HEADER}; expected an empty folder or an eri3d dataset"
            )
    else:
        layout.check_header_matches(root, head, seed, n, config)
    if head is None or head["n"] != n:
        layout.write_atomically(root / layout.HEADER, layout.to_json(layout.header(seed, n, config)).encode())
    for name, data in ((layout.SCHEMA, layout.manifest_schema()), (layout.CONFIG, config)):
        text = layout.to_json(data).encode()
        if not (root / name).is_file() or (root / name).read_bytes() != text:
            layout.write_atomically(root / name, text)


_OLD_TEMPORARY = re.compile(r"^\..+\.\d+\.tmp$")
"""``.<name>.<pid>.tmp``: where an older version put the temporaries of the top-level files."""


def _plan(root: Path, n: int, seed: int, config: dict, removed: list[str]) -> tuple[dict[int, dict], list[int]]:
    """The records of complete samples (each file checked against its sha256, nothing else
    in the folder, the record what the generator makes for its index) and the indices
    still to make; rewrites the manifest with only the former, clears ``.tmp`` (left by a
    killed run) and removes what is not part of the set from ``samples/`` and older
    versions' temporaries from the top (named in ``removed``)."""
    shutil.rmtree(root / layout.TMP, ignore_errors=True)
    for name in sorted(os.listdir(root)):
        if _OLD_TEMPORARY.match(name) and (root / name).is_file():
            os.unlink(root / name)
            removed.append(name)
    found = layout.read_manifest(root).records
    records, todo = {}, []
    for index in range(n):
        record = found.get(index)
        for rel in layout.unlisted_files(root, record) if record is not None else ():
            path = root / rel.rstrip("/")
            shutil.rmtree(path) if rel.endswith("/") else os.unlink(path)
            removed.append(rel)
        if layout.is_done(root, record, sample_seed(seed, index)) and _as_generated(record, config):
            records[index] = record
        else:
            todo.append(index)
    samples = root / layout.SAMPLES
    if samples.is_dir():
        folders = {layout.sample_folder(i).split("/")[1] for i in range(n)}
        for name in sorted(os.listdir(samples)):
            if name not in folders or not (samples / name).is_dir():
                path = samples / name
                shutil.rmtree(path) if path.is_dir() and not path.is_symlink() else os.unlink(path)
                removed.append(f"{layout.SAMPLES}/{name}")
    layout.rewrite_manifest(root, records)
    return records, todo


def _as_generated(record: dict, config: dict) -> bool:
    """Whether ``record`` is the one the generator makes (an edited label or parameter is not)."""
    seed = record["seed"]
    return record == layout.make_record(record["index"], seed, draw_parameters(config, seed), record["files"])


# --- local processes ------------------------------------------------------------------------


def _run_pool(task, todo: list[int], workers: int, done) -> None:
    """``task(index)`` for every index in ``workers`` spawned processes. A worker that dies
    (killed, out of memory) breaks the pool with an error instead of hanging the run."""
    ctx = multiprocessing.get_context("spawn")
    pool = concurrent.futures.ProcessPoolExecutor(
        min(workers, len(todo)), mp_context=ctx, initializer=_worker_init, initargs=(os.getpid(),)
    )
    try:
        futures = [pool.submit(task, index) for index in todo]
        for future in concurrent.futures.as_completed(futures):
            done(*future.result())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _worker_init(parent: int) -> None:
    """A pool worker: leaves Ctrl-C to the parent, and dies with it (a killed parent must
    not leave workers writing into the folder a resumed run works in)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # died before prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    _one_thread_per_process()


def _one_thread_per_process() -> None:
    """Worker processes are the parallelism: each renders (llvmpipe) and warps (numba) on one
    thread, unless the environment sets ``LP_NUM_THREADS`` / ``NUMBA_NUM_THREADS``. Results
    do not depend on thread counts (every pixel is computed alone)."""
    os.environ.setdefault("LP_NUM_THREADS", "1")  # read when the EGL context is created
    if "NUMBA_NUM_THREADS" not in os.environ:
        import numba

        numba.set_num_threads(1)


def _watch_parent(parent: int) -> None:
    while True:  # portable fallback of PR_SET_PDEATHSIG
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


# --- Dask -----------------------------------------------------------------------------------


def _run_dask(client, out: str, config: dict, seed: int, todo: list[int], done) -> None:
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    futures = client.map(
        dask_task,
        todo,
        out=out,
        config=config,
        master_seed=seed,
        key=[f"eri3d-sample-{index:06d}-{token}" for index in todo],
        retries=1,
    )
    try:
        for future in as_completed(futures):
            done(*future.result())
    finally:
        client.cancel(futures)


_RENDER_THREAD: concurrent.futures.ThreadPoolExecutor | None = None
_RENDER_THREAD_LOCK = threading.Lock()


def dask_task(index: int, *, out: str, config: dict, master_seed: int) -> tuple[dict, dict]:
    """:func:`produce_sample` as a Dask task: run on the worker process's one render thread."""
    global _RENDER_THREAD
    with _RENDER_THREAD_LOCK:
        if _RENDER_THREAD is None:
            _RENDER_THREAD = concurrent.futures.ThreadPoolExecutor(
                1, thread_name_prefix="eri3d-render", initializer=_one_thread_per_process
            )
    return _RENDER_THREAD.submit(produce_sample, out, config, master_seed, index).result()
