"""What a worker process has loaded and built before its first run: the executors' preload.

The local workers' server (``executor.worker_context``) imports this module once and forks
every worker from it, and a LocalCluster's workers import it on start; either way each run
then starts with the first-use costs already paid, in one process for all workers instead
of in every worker's first run (~0.35 s of it, measured 15 Dec: a local or Dask worker's first
run took 2.0-2.25 s against 1.6-1.9 s for the runs after it):

- the simulation, the servo pipeline, the MCAP writer and matplotlib (``experiment.run``; the
  ROS bag writers load with their format);
- the log's type store (its ~25 definitions parsed);
- matplotlib's font look-up and its mathtext parser (the figures' axis labels use both);
- then everything it holds is frozen out of the garbage collector (``gc.freeze``): a forked
  worker's first collection would otherwise walk the ~100,000 objects of these imports and
  write to every page of them (their copy on write), ~0.05 s before its first run could start
  (measured 24 Dec: a worker took its first task 0.08-0.13 s after the server's preload, now
  0.025 s; the same for the processes that draw a batch's figures); the workers share those
  pages with the server instead.

Nothing here changes what a run computes or writes.
"""

from __future__ import annotations

import gc

import avs_cli.experiment.run  # noqa: F401 - pybullet, OpenCV, matplotlib, the pipeline
from avs_cli.experiment.plots import warm_up
from avs_cli.logio.convert import typestore

typestore()
warm_up()
gc.freeze()
