"""The simulated cell: bag, scene, air, grippers, controller, fault monitor, ground truth.

* :mod:`~sim.physics.bag`: the parameterised two-handle bag mesh and the named bag set.
* :mod:`~sim.physics.scene`: the MJCF scene (table, camera, lights, grippers, objects).
* :mod:`~sim.physics.air`: drag, inflation pressure and table friction (MuJoCo has no air).
* :mod:`~sim.physics.arms`: floating parallel-jaw grippers and the grasp-constraint pool.
* :mod:`~sim.physics.control`: the controller that steps the scene and moves the grippers.
* :mod:`~sim.physics.monitor`: NaN and strain fault detection.
* :mod:`~sim.physics.geometry`: geometric ground truth (opening, containment, masks).
* :mod:`~sim.physics.world`: :class:`~sim.physics.world.Physics`, all of the above as one cell.
"""
