"""The paper's numbers, in one typed place.

Every default here is read from Chen et al., *AutoBag* (ICRA 2023), Method and Appendix,
unless its docstring says "not in the paper", in which case the value is ours and the
reason is given. Leaves, skills and backends take their defaults from :data:`PAPER`;
a tree file overrides them per node or through its ``parameters`` block.

Two inconsistencies in the paper are resolved here and recorded in ``docs/parameters.md``:

* Shake amplitude is written "0.7 pi radian (40.1 deg)". 40.1 deg is 0.7 rad, and a
  wrist swing of 0.7 pi (126 deg) a side is outside what a YuMi wrist does at 0.4 Hz,
  so the amplitude is 0.7 rad.
* Dilate appears twice: d = 12 cm / 0.05 N m in the primitive list and d = 10 cm /
  0.02 N m for execution (Stage 2). AutoBag uses the execution values; the others
  would apply to data collection, whose policy never dilates, so they are not kept.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Thresholds:
    """Decision thresholds of the AutoBag flowchart (Appendix, Experiment Details).

    Attributes:
        S1: :math:`S^{(1)}`, bag area ratio below which Stage 1 shakes to expand.
        A1: :math:`A_{CH}^{(1)}`, normalised rim hull area for an upward opening.
        E1: :math:`E_{CH}^{(1)}`, maximum rim hull elongation for an upward opening.
        A2: :math:`A_{CH}^{(2)}`, normalised rim hull area for insertion.
        E2: :math:`E_{CH}^{(2)}`, maximum rim hull elongation for insertion.
        off_centre: Distance (m) of the bag centroid from the workspace centre beyond
            which the bag counts as off centre and is recentred. Not in the paper, which
            says only "when the bag is off the center"; 12 cm keeps a 50 cm bag inside
            the 70 cm table depth.
        handle_min_pixels: Fewest handle-class pixels for "handles visible". Not in the
            paper; 40 px filters isolated misclassified pixels at 128 px frames.

    """

    S1: float = 0.55
    A1: float = 0.15
    E1: float = 4.5
    A2: float = 0.45
    E2: float = 2.88
    off_centre: float = 0.12
    handle_min_pixels: int = 40


@dataclass(frozen=True)
class Plausibility:
    """Physical range of one segmented bag: outside it the perception result is not trusted.

    Not in the paper, which trusts every segmentation. A class map outside these limits
    cannot show one bag seen from above (an all-rim map, noise, a stray pixel), so
    :func:`~autobag_bt.perception.metrics.compute_metrics` marks it invalid
    (``plausible`` and ``valid`` false, ``reason`` saying which limit) and every condition
    leaf fails on it. Frames with no bag pixel at all are not judged: they show no bag.

    Attributes:
        min_area_ratio: Smallest S of a bag. Not in the paper; 0.02: a fiftieth of the
            laid-flat area (about 65 px at 160 x 120), far below a crumpled bag and far
            above a stray pixel.
        max_area_ratio: Largest S. Not in the paper; 2.0: a bag on the table covers at
            most its laid-flat area (S about 1), so twice that leaves room for a
            calibration that underestimates the flat area by half; a frame full of bag
            pixels measures 4 to 7.
        max_hull_area_ratio: Largest A_CH. Not in the paper; 2.0: A_CH is 1 for the
            widest opening by definition, a little more for a lifted bag's rim (nearer
            the camera); twice that leaves room for a hand-opened calibration that fell
            short of the widest opening.
        min_rim_on_bag: Smallest fraction of rim pixels that lie in rim regions touching
            the rest of the bag (an 8-connected region of rim pixels with a bag or handle
            pixel beside it). Not in the paper; 0.5, "mostly": a rim is the bag's edge and
            borders its walls or inside.

    """

    min_area_ratio: float = 0.02
    max_area_ratio: float = 2.0
    max_hull_area_ratio: float = 2.0
    min_rim_on_bag: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_area_ratio < self.max_area_ratio:
            raise ValueError(
                f"Plausibility: min_area_ratio {self.min_area_ratio} must be at least 0 and below "
                f"max_area_ratio {self.max_area_ratio}"
            )
        if not self.max_hull_area_ratio > 0.0:
            raise ValueError(f"Plausibility: max_hull_area_ratio {self.max_hull_area_ratio} must be above 0")
        if not 0.0 <= self.min_rim_on_bag <= 1.0:
            raise ValueError(f"Plausibility: min_rim_on_bag {self.min_rim_on_bag} must be in [0, 1]")


@dataclass(frozen=True)
class RecenterParams:
    """Recenter: grasp, lift, translate to the workspace centre, place.

    Attributes:
        lift_height: Height (m) the grasp point is lifted to. Not in the paper; 0.05 m:
            the bag is slid to the centre with the grasped part lifted, so a standing bag
            stays standing (lifted by its bottom from inside it would hang upside down).

    """

    lift_height: float = 0.05


@dataclass(frozen=True)
class RotateParams:
    """Rotate: grasp, lift, rotate the gripper by Euler angles, place.

    Attributes:
        lift_height: Height (m). Not in the paper; 0.01 m lifts the grasped part clear of
            the table while the rest of a standing bag stays on it (Stage 2 rotates a
            standing bag by its bottom, grasped through the opening).

    """

    lift_height: float = 0.01


@dataclass(frozen=True)
class ShakeParams:
    """Shake (Appendix): k_s = 3, amplitude 0.7 rad (40.1 deg), f = 0.4 Hz.

    Attributes:
        repetitions: :math:`k_s`, number of side-to-side wrist motions.
        amplitude: :math:`\\ell`, wrist rotation amplitude (rad).
        frequency: :math:`f` (Hz).
        lift_height: Height (m) of the grasp point while shaking. Not in the paper;
            0.45 m lets a 54 cm bag hang clear of the table.

    """

    repetitions: int = 3
    amplitude: float = 0.7
    frequency: float = 0.4
    lift_height: float = 0.45


@dataclass(frozen=True)
class FoldParams:
    """Fold (Appendix): d = 28 cm.

    Attributes:
        distance: :math:`d`, horizontal outward motion (m).
        lift_height: Height (m). Not in the paper; 0.20 m.

    """

    distance: float = 0.28
    lift_height: float = 0.20


@dataclass(frozen=True)
class CompressParams:
    """Compress (Appendix): k_c = 4, pause 0.9 s, grasp angle alpha = pi/7.

    Attributes:
        repetitions: :math:`k_c`, number of lift-and-press motions.
        pause: Pause (s) after every repetition to let the bag settle.
        alpha: Gripper angle with the horizontal plane (rad).
        lift_height: Height (m) each repetition lifts to. Not in the paper ("lift it up
            in midair"); 0.60 m lets a 52 cm bag held by its bottom hang clear of the table.

    """

    repetitions: int = 4
    pause: float = 0.9
    alpha: float = math.pi / 7
    lift_height: float = 0.60


@dataclass(frozen=True)
class FlipParams:
    """Flip (Appendix): alpha = 45 deg; both grippers rotate 180 deg.

    Attributes:
        alpha: Gripper angle with the horizontal plane (rad).
        rotation: Rotation of each gripper (rad).
        lift_height: Height (m). Not in the paper; 0.30 m.

    """

    alpha: float = math.radians(45.0)
    rotation: float = math.pi
    lift_height: float = 0.30


@dataclass(frozen=True)
class DilateParams:
    """Dilate (Appendix, Stage 2): theta = 0, d = 10 cm, alpha = pi/3, stop at 0.02 N m.

    Attributes:
        alpha: Gripper angle with the horizontal plane (rad).
        theta: Direction of the spread in the image plane (rad).
        distance: :math:`d`, distance each gripper moves (m).
        torque_limit: Stop when the wrist torque reaches this (N m).
        offset: Offset (m) of each gripper from the opening centre, to avoid collision
            ("0.02 cm" in the paper, which at YuMi finger sizes can only be 2 cm).

    """

    alpha: float = math.pi / 3
    theta: float = 0.0
    distance: float = 0.10
    torque_limit: float = 0.02
    offset: float = 0.02


@dataclass(frozen=True)
class PinPullParams:
    """Pin-Pull: pin with one gripper, close the other and lift to h or a torque limit.

    Attributes:
        height: :math:`h`, pull height (m). Not in the paper; 0.15 m stretches a
            handle without dragging the pinned side.
        torque_limit: Pull stops at this wrist torque (N m). Not in the paper; 0.3 N m.

    """

    height: float = 0.15
    torque_limit: float = 0.3


@dataclass(frozen=True)
class InsertParams:
    """Insert objects: grasp each at its known pose, release over the opening.

    Attributes:
        release_height: Height (m) above the table at which an object is released.
            Not in the paper; 0.20 m clears a standing bag's rim.

    """

    release_height: float = 0.20


@dataclass(frozen=True)
class SideInsertParams:
    """Side insertion (the "Side Ins." baseline, Supplement): push an object in through a sideways opening.

    The paper says only that "the robot then attempts to insert the object from the side";
    every value here is ours. The object is held by its top as for InsertObjects, turned so
    that its axis lies level and points at the bag's centre, and pushed in at a fixed height
    (the overhead camera cannot see the gap between the layers, so nothing measures it).

    Attributes:
        height: Height (m) of the object's axis above the table during the push. Not in
            the paper; 0.04 m: the 4 cm bottle's side clears the table by 2 cm and stays
            under a top layer lifted a few cm.
        standoff: Distance (m) outside the entry point at which the object's front starts.
            Not in the paper; 0.08 m keeps the level object clear of the rim as it comes down.
        depth: How far (m) past the entry point the object's front is pushed toward the
            bag's centre. Not in the paper; 0.15 m, a little past the 11 cm the held bottle
            reaches beyond the fingertips, so the whole bottle is past the rim.
        push_resist: Push (N) of the film on the object at which the push stops and it is let
            go where it is. Not in the paper; 15 N, InsertObjects' limit (the film pushed
            harder only stretches until it throws the bag).

    """

    height: float = 0.04
    standoff: float = 0.08
    depth: float = 0.15
    push_resist: float = 15.0


@dataclass(frozen=True)
class HandleFlingParams:
    """Grasp both handles, lift the bag into midair, shake it left-right, fling it vertically (the "Handles" baseline).

    The repetitions are the paper's (Supplement: "shakes the bag in the horizontal
    left-right direction 2 times", "flings the bag vertically 3 times"); amplitudes,
    frequencies and the height are not in the paper.

    Attributes:
        shake_repetitions: Horizontal left-right shakes: the paper's 2.
        fling_repetitions: Vertical flings: the paper's 3.
        lift_height: Height (m) the handles are lifted to and held at. Not in the paper;
            0.58 m lets the 49 cm train1 bag hang clear of the table below its handles
            at the bottom of every fling.
        shake_amplitude: Half-stroke (m) of each shake along the table's x. Not in the
            paper; 0.10 m.
        shake_frequency: Shakes a second (Hz). Not in the paper; 1.0 Hz.
        fling_amplitude: Half-stroke (m) of each fling, up and down about the lift height.
            Not in the paper; 0.08 m (the grippers reach at most 0.66 m, inside the 0.70 m limit).
        fling_frequency: Flings a second (Hz). Not in the paper; 1.0 Hz: the downstroke
            at up to 0.5 m/s draws air into the mouth.

    """

    shake_repetitions: int = 2
    fling_repetitions: int = 3
    lift_height: float = 0.58
    shake_amplitude: float = 0.10
    shake_frequency: float = 1.0
    fling_amplitude: float = 0.08
    fling_frequency: float = 1.0


@dataclass(frozen=True)
class HeldInsertParams:
    """Insert an object while one gripper holds the bag (the "Handles" baseline, Supplement).

    "The robot's right gripper releases the handle to grasp the object. Finally, the robot
    inserts the object at the center of the estimated bag opening while the other gripper
    still holds the bag." The arm is the paper's; the heights are ours.

    Attributes:
        release_clearance: Height (m) of the object's bottom above the rim's top (read from
            depth by the backend, as for Dilate) where it is let go. Not in the paper;
            0.05 m: the 13 cm bottle clears a hanging bag's rim and drops through the mouth.
        carry_height: Height (m) the object is carried at to the opening. Not in the paper;
            0.68 m: the bottle hangs 11 cm below the fingertips, so its bottom (0.57 m)
            clears the rim of a bag hanging from a 0.58 m gripper by its handle; under the
            0.70 m limit.

    """

    release_clearance: float = 0.05
    carry_height: float = 0.68


@dataclass(frozen=True)
class LiftParams:
    """Lift: raise both grippers.

    Attributes:
        height: Final gripper height (m). Not in the paper; 0.55 m lifts a 54 cm bag
            off the table.

    """

    height: float = 0.55


@dataclass(frozen=True)
class Protocol:
    """Experiment protocol (Experiments: Protocol).

    Attributes:
        max_actions: :math:`T`, actions allowed before the formal lift (Recenter not
            counted).
        objects: Number of objects to insert (two 2 oz spray bottles).

    """

    max_actions: int = 15
    objects: int = 2


@dataclass(frozen=True)
class PerceptionTrainingParams:
    """Training of the perception U-Net (Appendix, "Details of Perception Model").

    Attributes:
        batch_size: Frames a batch.
        lr: Adam's learning rate (the paper names Adam).
        weight_decay: Adam's L2 weight decay.
        val_fraction: Share of the bag states held out for validation (80/20 by bag
            state: every render of a state on one side).
        epochs: Training epochs (``autobag-bt train --epochs``). Not in the paper; the
            best epoch by validation IoU is kept, so more epochs only cost time.

    """

    batch_size: int = 8
    lr: float = 5e-4
    weight_decay: float = 1e-6
    val_fraction: float = 0.2
    epochs: int = 30


@dataclass(frozen=True)
class Parameters:
    """All paper parameters, grouped by primitive."""

    thresholds: Thresholds = field(default_factory=Thresholds)
    plausibility: Plausibility = field(default_factory=Plausibility)
    recenter: RecenterParams = field(default_factory=RecenterParams)
    rotate: RotateParams = field(default_factory=RotateParams)
    shake: ShakeParams = field(default_factory=ShakeParams)
    fold: FoldParams = field(default_factory=FoldParams)
    compress: CompressParams = field(default_factory=CompressParams)
    flip: FlipParams = field(default_factory=FlipParams)
    dilate: DilateParams = field(default_factory=DilateParams)
    pin_pull: PinPullParams = field(default_factory=PinPullParams)
    insert: InsertParams = field(default_factory=InsertParams)
    side_insert: SideInsertParams = field(default_factory=SideInsertParams)
    handle_fling: HandleFlingParams = field(default_factory=HandleFlingParams)
    held_insert: HeldInsertParams = field(default_factory=HeldInsertParams)
    lift: LiftParams = field(default_factory=LiftParams)
    protocol: Protocol = field(default_factory=Protocol)
    perception_training: PerceptionTrainingParams = field(default_factory=PerceptionTrainingParams)

    def replace(self, group: str, **changes: float) -> Parameters:
        """Return a copy with fields of one group changed.

        Args:
            group: Field name of the group, e.g. ``"shake"``.
            **changes: New values for fields of that group.

        Returns:
            A new :class:`Parameters`.

        """
        return dataclasses.replace(self, **{group: dataclasses.replace(getattr(self, group), **changes)})


PAPER = Parameters()
"""The paper's values. Immutable: use :meth:`Parameters.replace` for variants."""
