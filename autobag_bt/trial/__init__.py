"""The trial layer: one trial from a configuration, the loop that owns time, and sweeps.

* :mod:`~autobag_bt.trial.compose`: the composition root (tree, backend, perception,
  run log) of one trial.
* :mod:`~autobag_bt.trial.loop`: ticks the tree, stops the robot safely, writes the result.
* :mod:`~autobag_bt.trial.result`: a run's status and result.
* :mod:`~autobag_bt.trial.runlog`: the run directory; :mod:`~autobag_bt.trial.rundir`: output
  directories checked before anything runs.
* :mod:`~autobag_bt.trial.signals`: Ctrl-C and SIGTERM end a trial the same way.
* :mod:`~autobag_bt.trial.judge`: a trial judged in the paper's terms.
* :mod:`~autobag_bt.trial.thresholds`: the thresholds a tree decides on, recorded with a trial.
* :mod:`~autobag_bt.trial.sweep` and :mod:`~autobag_bt.trial.summary`: seeded trials in
  parallel and their table.
"""
