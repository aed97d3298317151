"""The perception layer: from an overhead frame to a segmentation, metrics and grasp points.

* :mod:`~autobag_bt.perception.segmentation`: the four classes and the class-map type.
* :mod:`~autobag_bt.perception.service`: segments each frame once, for every leaf.
* :mod:`~autobag_bt.perception.registry`: models found by name through entry points
  (``autobag_bt.perception``); :mod:`~autobag_bt.perception.oracle` is the simulator's
  ground truth.
* :mod:`~autobag_bt.perception.metrics`: S, A_CH and E_CH of one segmentation.
* :mod:`~autobag_bt.perception.grasping`: grasp points by the paper's rules.
* :mod:`~autobag_bt.perception.uv_labels`: training labels from UV frames.
* :mod:`~autobag_bt.perception.overlay`: class colours drawn over a frame.
"""
