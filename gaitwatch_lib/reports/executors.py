"""Where a study run's jobs execute: local worker processes, or a Dask cluster.

Both are :class:`concurrent.futures.Executor` objects, so the study run
(:mod:`gaitwatch_lib.reports.pipeline`) submits the same jobs to either:

- :func:`local_executor`: ``workers`` lanes on this machine (:class:`LocalExecutor`).
  A lane is one process (started with ``spawn``, as on every platform) of one
  of two kinds: a *compute* worker, which imports the library once and runs
  the validations, the tuning, the series and the summary; or a *report*
  worker, which imports only papermill and nbconvert and drives one warm
  notebook kernel (:mod:`gaitwatch_lib.reports.kernels`). A lane switches kind
  when a job of the other kind finds it idle (its process stops, a new one
  starts). The two kinds are not mixed in one process because both would then
  hold the library: a compute worker is about 300 MB, a report worker 60-70 MB
  beside its kernel's 230-270 MB, so ``workers`` lanes hold at most ``workers``
  sets of the library's imports, not ``2 * workers``. The workers ignore
  Ctrl-C, which the study run handles (it stops them and their kernels).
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
import threading


#: The two kinds of local worker (a job function's ``lane`` attribute names its kind; default compute).
COMPUTE, REPORT = "compute", "report"


def lane_of(fn) -> str:
    """The kind of worker that runs job function ``fn``: ``fn.lane`` if set, else :data:`COMPUTE`."""
    return getattr(fn, "lane", COMPUTE)


def _compute_worker_init() -> None:
    """A compute worker: Ctrl-C is the study run's to handle; the library imported once."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from gaitwatch_lib.reports import summary  # noqa: F401  (it imports the validation and tuning code)


def _report_worker_init() -> None:
    """A report worker: Ctrl-C is the study run's; papermill and nbconvert imported; the kernel stopped at exit."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from multiprocessing import util

    from gaitwatch_lib.reports import kernels, runner

    runner._exporter()  # nbconvert's HTML exporter and its templates, once
    util.Finalize(None, kernels.shutdown_warm_kernel, exitpriority=10)


_INIT = {COMPUTE: _compute_worker_init, REPORT: _report_worker_init}


class LocalExecutor:
    """``workers`` lanes of local worker processes, each a compute or a report worker (see the module docstring).

    It runs at most ``workers`` jobs at once (:attr:`slots`); the study run's
    scheduler never submits more. :meth:`submit` routes a job by
    :func:`lane_of` its function: to an idle lane of that kind, else to an
    empty lane, else to an idle lane of the other kind, whose process is
    stopped first. A lane whose process died gets a new one for its next job.
    """

    def __init__(self, workers: int):
        self.slots = int(workers)
        self._pools: list = [None] * self.slots  #: per lane: (kind, single-process ProcessPoolExecutor) or None
        self._jobs: list = [None] * self.slots  #: per lane: the future of the job it runs, or None
        self._lock = threading.Lock()
        self.switches = 0  #: lanes whose process was replaced by one of the other kind

    #: The study run's scheduler holds the reports back while compute jobs may follow (see pipeline._Scheduler).
    separate_kinds = True

    def _idle(self, i: int) -> bool:
        return self._jobs[i] is None or self._jobs[i].done()

    def _lane_for(self, kind: str) -> int:
        lanes = range(self.slots)
        for i in lanes:  # a lane whose process died (its job failed with BrokenProcessPool) starts afresh
            if self._pools[i] is not None and getattr(self._pools[i][1], "_broken", False):
                self._pools[i][1].shutdown(wait=False)
                self._pools[i], self._jobs[i] = None, None
        for i in lanes:
            if self._pools[i] is not None and self._pools[i][0] == kind and self._idle(i):
                return i
        for i in lanes:
            if self._pools[i] is None:
                return i
        for i in lanes:
            if self._idle(i):
                self._pools[i][1].shutdown(wait=True)  # its kernel, if any, stops with it
                self._pools[i], self._jobs[i] = None, None
                self.switches += 1
                return i
        raise RuntimeError(f"LocalExecutor: a job submitted while all {self.slots} lane(s) are busy")

    def submit(self, fn, *args, **kwargs):
        kind = lane_of(fn)
        if kind not in _INIT:
            raise ValueError(f"{getattr(fn, '__name__', fn)!r}: lane={kind!r}; expected one of {sorted(_INIT)}")
        with self._lock:
            i = self._lane_for(kind)
            if self._pools[i] is None:
                pool = cf.ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                              initializer=_INIT[kind])
                self._pools[i] = (kind, pool)
            fut = self._pools[i][1].submit(fn, *args, **kwargs)
            self._jobs[i] = fut
            return fut

    def pids(self) -> list:
        """The process ids of the lanes' workers now (not their kernels)."""
        with self._lock:
            return [pid for lane in self._pools if lane is not None
                    for pid in list((getattr(lane[1], "_processes", None) or {}).keys())]

    def shutdown(self, wait: bool = True, cancel_futures: bool = False) -> None:
        with self._lock:
            pools = [lane[1] for lane in self._pools if lane is not None]
        for pool in pools:
            pool.shutdown(wait=wait, cancel_futures=cancel_futures)


def local_executor(workers: int) -> LocalExecutor:
    """``workers`` local lanes of worker processes (see the module docstring).

    Raises
    ------
    ValueError
        ``workers`` below 1.
    """
    if int(workers) < 1:
        raise ValueError(f"workers={workers!r}: must be at least 1")
    return LocalExecutor(int(workers))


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
