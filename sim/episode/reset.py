"""The reset loop: a seeded initial state of the requested tier, checked by the tier classifier.

"We initialize the bag by compressing and then adjusting it to make it fall into one of
the tiers" (Experiments, Protocol): make a state (:func:`sim.episode.initial.initial_state`),
let it come to rest, classify it (:func:`sim.episode.tiers.classify`), and adjust (a
stronger recipe, new random draws) until the classifier agrees.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from autobag_bt.robot.backend import BagCalibration
from sim.episode.initial import initial_state
from sim.episode.tiers import classify
from sim.physics.monitor import PhysicsError
from sim.physics.world import Physics

TIERS = (1, 2, 3)
"""The paper's initial-state tiers (Experiments, Protocol)."""
TIER_ATTEMPTS = 8
"""Adjustments tried per reset until the state falls into the requested tier."""
RESET_REST_MAX = 8.0
"""Longest wait (simulated s) for a new initial state to come to rest before its tier is checked."""


class TierMismatchError(RuntimeError):
    """No initial state of the requested tier could be made for this seed.

    Attributes:
        check: The tier classifier's report on the last state made (``None`` when every
            attempt blew up before it could be checked).
    """

    def __init__(self, message: str, check: dict[str, Any] | None = None) -> None:
        super().__init__(message)
        self.check = check


@dataclass(frozen=True)
class Episode:
    """The start of a trial.

    Attributes:
        tier: The tier of its initial state.
        check: The tier classifier's report (requested tier, attempts, measures).
    """

    tier: int
    check: dict[str, Any]


def reset_episode(
    physics: Physics,
    *,
    seed: int,
    tier: int | None,
    labels: Callable[[], np.ndarray],
    calibration: BagCalibration,
    frame_size: tuple[int, int],
) -> Episode:
    """Put the cell into a seeded initial state of ``tier`` (drawn from the seed if ``None``).

    Args:
        physics: The cell (cleared here before every attempt).
        seed: Trial seed: with the tier it fixes the state.
        tier: 1, 2 or 3; ``None`` draws one from the seed.
        labels: The overhead ground-truth class map of the current state.
        calibration: Metric normalisers of this bag.
        frame_size: ``(width, height)`` of the overhead frame the labels have.

    Returns:
        The episode: its tier and the classifier's check.

    Raises:
        ValueError: For a tier not in :data:`TIERS`.
        TierMismatchError: If no attempt made a state of the tier.
    """
    rng = np.random.default_rng(seed)
    tier = int(rng.choice(TIERS)) if tier is None else int(tier)
    if tier not in TIERS:
        raise ValueError(f"tier must be one of {TIERS}, got {tier!r}")
    report = None
    last_error: Exception | None = None
    for attempt in range(TIER_ATTEMPTS):
        physics.clear()
        try:
            initial_state(physics, tier, rng, strength=1.0 + 0.5 * attempt)
            # Classified at rest: a squeezed bag let go moves on for seconds, and the
            # controller's first picture must show the state whose tier was checked.
            physics.ctl.settle(RESET_REST_MAX)
            physics.monitor.check(force=True)
        except PhysicsError as e:  # this adjustment blew up: try the next one
            last_error = e
            continue
        report = classify(physics.bag_state(*frame_size), labels(), calibration)
        if report.tier == tier:
            break
    if report is None:
        raise TierMismatchError(f"every tier-{tier} adjustment for seed {seed} was unstable: {last_error}")
    check = {"requested": tier, "attempts": attempt + 1, **report.to_dict()}
    if report.tier != tier:
        raise TierMismatchError(
            f"no tier-{tier} state in {TIER_ATTEMPTS} attempts for seed {seed}: "
            f"the last was tier {report.tier} ({report.reason}); another seed may have one "
            "(docs/sim.md, 'Initial states are checked against their tier')",
            check,
        )
    physics.monitor.rebase()
    return Episode(tier=tier, check=check)
