"""Imported by the workers' server only, last of its preload: its exit skips the teardown.

The server (``executor.worker_context``: the forkserver every local worker, a LocalCluster's
nannies and ``side_by_side``'s processes fork from) exits when the command that started it
does. It inherited the command's stdout and stderr, so whoever reads those to their end (a CI
log, ``subprocess.run(..., capture_output=True)``, ``out=$(avs batch ...)``, the test suite)
waited for it too: for the interpreter's teardown of the simulation, OpenCV, matplotlib and
pydantic's models it has imported, 0.13-0.25 s after the command itself had exited (measured
15 Dec on `avs batch` of one short run: the pipes' end came 0.13-0.25 s after the command's
exit, 0.001-0.006 s with this module). The server holds nothing to flush or close: it writes
no file, and its children (which fork before this runs, and end with ``os._exit`` as
multiprocessing's children do) are the command's to stop.

Registered last, this handler runs first of the server's exit handlers (they run in reverse
order) and ends the process at once; no other process imports this module.
"""

from __future__ import annotations

import atexit
import os

atexit.register(os._exit, 0)
