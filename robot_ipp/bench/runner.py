"""Run independent benchmark cells: a local process pool (default) or a Ray cluster.

The only Ray importer (Ray is an optional extra: ``pip install 'robot-ipp[ray]'``). Workers run
one cell at a time with one torch/BLAS thread each (set before torch loads), so N workers use N
cores and per-cell wall times are comparable across backends.

``run_cells(fn, cells, ...)`` yields ``(cell, result)`` as cells finish, in completion order;
``fn`` must be a picklable top-level function of one argument. On Ctrl-C or SIGTERM the workers
are stopped and KeyboardInterrupt reaches the caller (the finished cells were yielded before).
``ray_address``: None starts a local single-machine Ray cluster of ``workers`` CPUs for the sweep
(Ray 2.x dropped its serial "local mode"); otherwise the address of a running cluster (``ray
start --head`` prints it).
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterator

from robot_ipp.errors import UserError, sigterm_as_interrupt

BACKENDS = ("process", "ray")
_THREAD_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _init_worker() -> None:
    """One BLAS/OpenMP thread, and Ctrl-C left to the parent: a terminal sends SIGINT to the
    whole job, and the parent stops the workers and keeps the finished cells (a worker that
    raised KeyboardInterrupt itself would print a traceback)."""
    for var in _THREAD_VARS:
        os.environ[var] = "1"
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def check_workers(workers: int) -> int:
    """A sweep's worker count, checked before anything is drawn or written."""
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    return workers


def run_cells(fn: Callable[[dict], dict], cells: list[dict], workers: int, backend: str = "process",
              ray_address: str | None = None) -> Iterator[tuple[dict, dict]]:
    if backend not in BACKENDS:
        raise UserError(f"unknown backend '{backend}'; use one of {', '.join(BACKENDS)}")
    check_workers(workers)
    if not cells:
        return
    with sigterm_as_interrupt():  # the sweep's cleanup stops the workers, which SIGTERM alone would leave running
        yield from _run(fn, cells, workers, backend, ray_address)


def _run(fn, cells, workers, backend, ray_address):
    if backend == "ray":
        yield from _run_ray(fn, cells, workers, ray_address)
        return
    import multiprocessing

    # spawn: a clean interpreter per worker, so the one-thread setting precedes torch's import
    pool = multiprocessing.get_context("spawn").Pool(min(workers, len(cells)), initializer=_init_worker)
    try:
        for i, result in pool.imap_unordered(_indexed, [(fn, i, cell) for i, cell in enumerate(cells)]):
            yield cells[i], result
        pool.close()
    finally:
        pool.terminate()  # Ctrl-C or an error: running cells are dropped (they were not written)
        pool.join()


def _indexed(job):
    fn, i, cell = job
    return i, fn(cell)


def check_ray_address(address: str, timeout_s: float = 5.0) -> None:
    """One line when nothing answers at a ``--ray-address`` of the form [ray://]HOST:PORT (Ray
    itself would retry for minutes and fill stderr); "auto" and other forms are left to Ray."""
    import socket

    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as e:
        raise UserError(f"--ray-address {address}: no Ray cluster answers there ({e.strerror or e}); start one with "
                        "`ray start --head`, or drop --ray-address for a local one") from None


def _run_ray(fn, cells, workers, address):
    try:
        import ray
    except ImportError:
        raise UserError("--backend ray needs Ray: pip install 'robot-ipp[ray]'") from None
    started = not ray.is_initialized()
    if started and address:
        check_ray_address(address)
    if started:
        kw = {"address": address} if address else {"num_cpus": workers, "include_dashboard": False}
        ray.init(runtime_env={"env_vars": {var: "1" for var in _THREAD_VARS}}, log_to_driver=False, **kw)
    try:
        remote = ray.remote(num_cpus=1)(fn)
        refs = {remote.remote(cell): cell for cell in cells}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield refs[ref], ray.get(ref)
    finally:
        if started:
            ray.shutdown()
