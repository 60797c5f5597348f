"""Imported by the workers' server only, first of its preload: the server ends with its client.

The server (``executor.worker_context``: the forkserver every local worker, a LocalCluster's
nannies and ``side_by_side``'s processes fork from) inherited the command's stdout and stderr,
so whoever reads those to their end (a CI log, ``subprocess.run(..., capture_output=True)``,
``avs batch ... | tee``, the test suite) waits for the server as well as for the command. Left
to itself, the server noticed its client's exit only in its serving loop, after its preload
(~1.3 s of importing the simulation, OpenCV and matplotlib: a command refused at once kept
its pipes open that long), and then tore its interpreter down (measured 15 Dec on ``avs batch``
of one short run, the pipes' end came 0.11-0.25 s after the command's exit, now 0-12 ms;
``benchmarks/executor_speed.py --parts e``).

So, on Linux, the server asks the kernel for SIGKILL when its client exits
(``PR_SET_PDEATHSIG``), whenever that is; elsewhere its exit skips the teardown
(``os._exit`` at exit). Either way nothing is lost: the server writes no file, and its
children (workers, which do not inherit the signal) are the command's to stop, as before.
The signal follows the *thread* that started the server: the commands start it from their
main thread (``executor.prestart``, ``cli/early_workers.py``); one started from a thread that
ends before its process would end with it, and multiprocessing starts a new server for the
next worker (``forkserver.ensure_running`` checks that it is alive).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import signal
import sys

#: ``prctl`` option: the signal this process gets when its parent exits (linux/prctl.h)
PR_SET_PDEATHSIG = 1


def _die_with_parent() -> bool:
    """Ask the kernel to kill this process when its parent exits; False where it cannot."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


if not _die_with_parent():
    atexit.register(os._exit, 0)
