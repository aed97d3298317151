"""MuJoCo simulation backend of autobag-bt: a plastic shopping bag, two grippers, objects.

Importing this package selects the EGL offscreen GL platform unless ``MUJOCO_GL`` is
already set, so rendering works headless on CPU (Mesa llvmpipe).

Modules:
    bag: the parameterised two-handle bag mesh and the named bag set :data:`~sim.bag.BAGS`.
    scene: the MJCF scene (table, camera, lights, grippers, objects) and its indices.
    air: drag and inflation pressure (MuJoCo has no air).
    arms: floating parallel-jaw grippers and the grasp-constraint pool.
    monitor: NaN / strain fault detection.
    metrics: geometric ground truth (opening, containment, self-intersection, masks).
    skills: the primitives, executed physically.
    backend: :class:`~sim.backend.MujocoBackend`, registered as backend ``mujoco``.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
