"""Rendering: the overhead camera's RGB, UV and label frames, and the motion video.

* :mod:`~sim.render.overhead`: :class:`~sim.render.overhead.SceneRenderer`.
* :mod:`~sim.render.recorder`: frames of the cell in motion (a three-quarter view).
"""
