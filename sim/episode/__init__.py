"""Episodes: the paper's three initial-state tiers, made from a seed and checked.

* :mod:`~sim.episode.initial`: the recipes ("compressing and then adjusting").
* :mod:`~sim.episode.tiers`: the tier classifier.
* :mod:`~sim.episode.reset`: the reset loop that adjusts until the classifier agrees.
"""
