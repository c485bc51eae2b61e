"""Where a study run's jobs execute: local worker processes, or a Dask cluster.

Both are :class:`concurrent.futures.Executor` objects, so the study run
(:mod:`gaitwatch_lib.reports.pipeline`) submits the same jobs to either:

- :func:`local_executor`: ``workers`` processes on this machine (started with
  ``spawn``, as on every platform), each importing the library once and
  keeping one warm notebook kernel (:mod:`gaitwatch_lib.reports.kernels`);
  they ignore Ctrl-C, which the study run handles (it stops them and their
  kernels).
- :func:`cluster_executor`: the workers of a running Dask distributed
  scheduler (``gaitwatch study run --scheduler tcp://host:8786``); every
  worker thread keeps its own warm kernel. The workers need the project's
  environment (the same ``environment.toml``; its kernel ``gaitwatch``
  registered) and must see the study's files and the output folder at the
  same paths as this machine (a cluster's shared file system): the jobs read
  the recordings and write the reports there, and only small records travel
  back. Dask's job-queue integration (``dask-jobqueue``) starts such workers on
  SLURM, PBS, SGE or LSF; the README shows how.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import signal


def _worker_init() -> None:
    """A local worker: Ctrl-C is the study run's to handle; the library imported once; the kernel stopped at exit."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from multiprocessing import util

    from gaitwatch_lib.reports import kernels, summary  # noqa: F401  (summary imports the validation and tuning code)

    util.Finalize(None, kernels.shutdown_warm_kernel, exitpriority=10)


def local_executor(workers: int) -> cf.ProcessPoolExecutor:
    """``workers`` local worker processes (see the module docstring).

    Raises
    ------
    ValueError
        ``workers`` below 1.
    """
    if int(workers) < 1:
        raise ValueError(f"workers={workers!r}: must be at least 1")
    return cf.ProcessPoolExecutor(max_workers=int(workers), mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_worker_init)


class ClusterExecutor:
    """A Dask distributed client's executor, with the client it needs closed by :meth:`shutdown`."""

    def __init__(self, address: str, timeout_s: float = 20.0):
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - distributed is in the run environment
            raise RuntimeError("--scheduler needs the 'distributed' package (in environment.toml's run profile); "
                               "run `python3 bootstrap.py env`") from exc
        try:
            self.client = Client(address, timeout=f"{float(timeout_s)}s")
        except OSError as exc:
            raise ConnectionError(f"--scheduler {address!r}: no Dask scheduler answered there ({exc})") from exc
        self.address = address
        self._executor = self.client.get_executor(pure=False)  # every job runs, even with equal arguments

    @property
    def slots(self) -> int:
        """Worker threads of the cluster now (at least 1)."""
        return max(1, sum(self.client.nthreads().values()))

    def submit(self, fn, *args, **kwargs):
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        self._executor.shutdown(wait=wait)
        self.client.close()


def cluster_executor(address: str, timeout_s: float = 20.0) -> ClusterExecutor:
    """The workers of the Dask scheduler at ``address`` (``tcp://host:port``; see the module docstring).

    ``timeout_s``: how long to wait for the scheduler to answer (s).

    Raises
    ------
    ConnectionError
        No scheduler answers at ``address``.
    """
    if not isinstance(address, str) or not address.strip():
        raise ValueError(f"scheduler={address!r}: give the scheduler's address, e.g. tcp://10.0.0.5:8786")
    return ClusterExecutor(address.strip(), timeout_s)


def slots(executor) -> int:
    """How many jobs the executor runs at once."""
    n = getattr(executor, "slots", None)
    if n is not None:
        return int(n)
    return int(getattr(executor, "_max_workers", 1))
