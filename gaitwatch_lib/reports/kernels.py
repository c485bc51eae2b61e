"""Warm kernels: one Jupyter kernel per build worker, reused from one notebook to the next.

Starting a kernel and importing numpy, scipy, pandas, matplotlib and the
library in it costs 3-4 s, more than drawing a trial report. A build worker
therefore keeps its kernel (:class:`WarmKernel`) and runs its notebooks in it
one after the other. Before every notebook but the first, the kernel is reset:
the user namespace is cleared (every name a notebook defined, and the
output history; as ``%reset -f`` but without its history purge and garbage
collection, which cost 0.3 s), every figure is closed,
matplotlib's settings return to its defaults (each notebook's
``notebook.setup()`` then applies the project style) and the working
directory returns to ``notebooks/``. Imported modules stay imported: that is
the saving. A notebook that fails, times out or loses its kernel ends that
kernel; the next notebook gets a fresh one. Execution counts are numbered per
notebook (by nbclient), so a report looks the same whichever kernel ran it.

Isolation is thus per notebook namespace, not per process; a notebook that
relied on a name left by another would fail in JupyterLab and under nbval,
which both start fresh kernels (the test suite runs nbval on every report).
"""

from __future__ import annotations

import contextlib
import threading
import time

KERNEL_NAME = "gaitwatch"

_RESET_CODE = """\
_ip = get_ipython()
for _name in [n for n in _ip.user_ns if not n.startswith("_") and n not in _ip.user_ns_hidden]:
    del _ip.user_ns[_name]
_ip.displayhook.flush()  # the output history (Out, _, __, ___)
import matplotlib as _mpl, matplotlib.pyplot as _plt, os as _os
_plt.close("all"); _mpl.rcdefaults(); _os.chdir({cwd!r})
_ip.execution_count = 1
del _mpl, _plt, _os, _ip, _name
"""


class KernelResetError(RuntimeError):
    """The kernel did not reset cleanly (it is then replaced)."""


class WarmKernel:
    """A kernel kept between notebooks (see the module docstring).

    Parameters
    ----------
    kernel_name : str, default "gaitwatch"
        The Jupyter kernel spec (the project's, registered by ``bootstrap.py``).
    cwd : str or path
        The kernel's working directory (``notebooks/``, as papermill's ``cwd``).
    """

    def __init__(self, kernel_name: str = KERNEL_NAME, cwd=None):
        self.kernel_name = kernel_name
        self.cwd = str(cwd) if cwd is not None else None
        self.km = None
        self.notebooks = 0  #: notebooks run in the current kernel

    # -- the kernel's life ---------------------------------------------------
    def _alive(self) -> bool:
        if self.km is None:
            return False
        from jupyter_core.utils import run_sync

        try:
            return bool(self.km.has_kernel and run_sync(self.km.is_alive)())
        except Exception:  # a broken manager counts as dead
            return False

    def shutdown(self) -> None:
        """Stop the kernel (now, without waiting for it to finish anything)."""
        km, self.km, self.notebooks = self.km, None, 0
        if km is not None:
            km.close_clients()
        if km is not None and km.has_kernel:
            from jupyter_core.utils import run_sync

            with contextlib.suppress(Exception):
                run_sync(km.shutdown_kernel)(now=True)

    def _reset(self) -> None:
        from jupyter_client.blocking import BlockingKernelClient

        kc = BlockingKernelClient()
        kc.load_connection_info(self.km.get_connection_info())
        kc.start_channels(iopub=False, stdin=False, hb=False)  # the reply on the shell channel is all we need
        try:
            msg_id = kc.execute(_RESET_CODE.format(cwd=self.cwd or "."), silent=True, store_history=False)
            deadline = time.monotonic() + 60
            while True:
                reply = kc.get_shell_msg(timeout=max(0.1, deadline - time.monotonic()))
                if reply["parent_header"].get("msg_id") == msg_id:
                    break
        finally:
            kc.stop_channels()
        if reply["content"].get("status") != "ok":
            raise KernelResetError(f"kernel reset failed: {reply['content'].get('evalue', reply['content'])}")

    # -- running a notebook ----------------------------------------------------
    def execute(self, notebook_path, parameters: dict, timeout_s: int = 600):
        """Execute a notebook with papermill in this kernel; return the executed notebook node.

        Raises what :func:`papermill.execute_notebook` raises (a cell's error:
        ``PapermillExecutionError``); the kernel is then replaced for the next
        notebook.
        """
        import papermill

        if not self._alive():
            self.shutdown()
            # nbclient starts it (in papermill's cwd) on first use and, not owning it, keeps it running
            self.km = _manager(self.kernel_name)
        elif self.notebooks:
            try:
                self._reset()
            except Exception:
                self.shutdown()
                self.km = _manager(self.kernel_name)
        try:
            nb = papermill.execute_notebook(
                str(notebook_path), None, parameters=dict(parameters), kernel_name=self.kernel_name,
                km=self.km, cwd=self.cwd, progress_bar=False, log_output=False,
                execution_timeout=timeout_s, report_mode=False)
        except BaseException:
            self.shutdown()  # a failed or interrupted notebook: its kernel's state is not trusted
            raise
        self.notebooks += 1
        return nb


def _manager(kernel_name: str):
    """An AsyncKernelManager that gives every notebook the same connected client, closed with the kernel.

    nbclient makes a client per notebook and waits for its channels to
    connect (0.2 s each: the first messages of a new subscription are lost);
    the kernel's one client stays connected instead. Messages left over from
    the previous notebook are ignored (nbclient matches replies to its own
    requests).
    """
    from jupyter_client.manager import AsyncKernelManager

    class _Manager(AsyncKernelManager):
        def client(self, **kwargs):
            kc = self.__dict__.get("_gw_client")
            if kc is None:
                kc = self.__dict__["_gw_client"] = super().client(**kwargs)
                start = kc.start_channels

                def start_once(*args, **kw):  # nbclient starts the channels of every client it is given
                    if not kc.__dict__.get("_gw_started"):
                        start(*args, **kw)
                        kc.__dict__["_gw_started"] = True

                kc.start_channels = start_once
            return kc

        def close_clients(self):
            kc = self.__dict__.pop("_gw_client", None)
            if kc is not None:
                with contextlib.suppress(Exception):
                    kc.stop_channels()

    return _Manager(kernel_name=kernel_name)


_LOCAL = threading.local()


def warm_kernel(cwd=None, kernel_name: str = KERNEL_NAME) -> WarmKernel:
    """This thread's warm kernel (one per build worker thread; created on first use)."""
    k = getattr(_LOCAL, "kernel", None)
    if k is None or k.cwd != (str(cwd) if cwd is not None else None) or k.kernel_name != kernel_name:
        if k is not None:
            k.shutdown()
        k = _LOCAL.kernel = WarmKernel(kernel_name, cwd)
    return k


def shutdown_warm_kernel() -> None:
    """Stop this thread's warm kernel, if it has one."""
    k = getattr(_LOCAL, "kernel", None)
    if k is not None:
        k.shutdown()
        _LOCAL.kernel = None
