"""MuJoCo simulation backend of autobag-bt: a plastic shopping bag, two grippers, objects.

Importing this package selects the EGL offscreen GL platform unless ``MUJOCO_GL`` is
already set, so rendering works headless on CPU (Mesa llvmpipe).

Laid out along dm_control's lines:

* :mod:`sim.backend`: :class:`~sim.backend.MujocoBackend`, registered as backend
  ``mujoco``; the adapter to :class:`autobag_bt.robot.backend.Backend` (outcomes, fault
  retry, snapshots). :mod:`sim.config`: its settings.
* :mod:`sim.physics`: the simulated cell (:class:`~sim.physics.world.Physics`): the bag
  mesh and scene, air, grippers, the controller that steps them, the fault monitor and
  the geometric ground truth.
* :mod:`sim.episode`: seeded initial states of the paper's tiers, their classifier and
  the reset loop.
* :mod:`sim.skills`: the primitives, executed physically, grouped by stage.
* :mod:`sim.render`: overhead RGB, UV and label frames; the motion video.
* :mod:`sim.demo`: primitives aimed from ground truth, for examples and probes.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
