"""The robot layer: what a backend offers and the one path a primitive takes to it.

* :mod:`~autobag_bt.robot.backend`: the :class:`~autobag_bt.robot.backend.Backend`
  protocol and the values it trades in (observations, outcomes, calibration).
* :mod:`~autobag_bt.robot.capabilities`: optional protocols a backend may also implement
  (motion video, ground truth for judging, trial information).
* :mod:`~autobag_bt.robot.registry`: backends found by name through entry points.
* :mod:`~autobag_bt.robot.camera` and :mod:`~autobag_bt.robot.workspace`: the
  pixel-to-table mapping and the limits every command is checked against.
* :mod:`~autobag_bt.robot.executor`: checks each primitive and runs it on the backend.

Nothing here imports a backend implementation (``sim/``, ``hardware/``).
"""
