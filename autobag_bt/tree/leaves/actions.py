"""Action leaves: one per primitive (Method, Action Primitives; Appendix).

Each leaf picks its grasp points with :mod:`autobag_bt.perception.grasping` from the current
segmentation, as the Appendix prescribes for AutoBag execution, and builds one typed
primitive. The ``grasp`` parameter switches to the data-collection sampling rules.

After a missed grasp a leaf does not grasp there again (:class:`~autobag_bt.tree.leaves.base.PrimitiveAction`);
where its rule gives the same point, :meth:`~autobag_bt.tree.leaves.base.PrimitiveAction.regrasp`
takes the Appendix's other rule for the primitive, away from the points that missed:
Compress walks on toward the bag centre, Shake and Fold sample the boundary, Rotate
samples the bag (its data-collection rule). Flip, Pin-Pull and the insertions have one
rule only: their leaf fails without sending.

The leaves that act on the opening read the rim's convex hull by default. For the AB-P
ablation (``trees/ablations/ab_p.yaml``), ``source: bag`` makes Rotate align the minor axis
of the whole bag's hull and the insertions aim into the bag's hull, and ``start: bag_centre``
makes Dilate start at the bag's centre instead of the opening's.

The tier-2 baselines (``trees/baselines/``, ``docs/baselines.md``) add ``aim: side_opening``
to Pin-Pull and three leaves of their own: SideInsert (Side Ins.), HandleFling and
HeldInsert (Handles).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, ClassVar

from py_trees.common import Status

from autobag_bt.params import PAPER
from autobag_bt.perception import grasping
from autobag_bt.perception.metrics import HULL_SOURCES, BagMetrics, compute_metrics
from autobag_bt.primitives import (
    Arm,
    Compress,
    Dilate,
    Flip,
    Fold,
    HandleFling,
    HeldInsert,
    InsertObjects,
    Lift,
    PinPull,
    Pixel,
    Primitive,
    Recenter,
    Rotate,
    Shake,
    SideInsert,
)
from autobag_bt.tree.leaves.base import PrimitiveAction
from autobag_bt.tree.nodes import NodeKind, ParamInfo, register_node

P = PAPER


def _height(default: float, doc: str = "Lift height.") -> ParamInfo:
    return ParamInfo(float, default_value=default, minimum=0.0, maximum=0.7, unit="m", description=doc)


def _angle(default: float, doc: str) -> ParamInfo:
    return ParamInfo(float, default_value=default, minimum=-7.0, maximum=7.0, unit="rad", description=doc)


def _grasp(default: str, *choices: str) -> ParamInfo:
    return ParamInfo(
        str, default_value=default, choices=(default, *choices), description="Grasp-point rule (Appendix)."
    )


def _source(what: str) -> ParamInfo:
    return ParamInfo(
        str,
        default_value=HULL_SOURCES[0],
        choices=HULL_SOURCES,
        description=f"Hull {what}: the rim's (AutoBag) or the whole bag's (AB-P).",
    )


def _opening(leaf: PrimitiveAction) -> BagMetrics:
    """The frame's metrics, with the opening measured on the hull the leaf's ``source`` names."""
    source = leaf.get_input("source")
    if source == "rim":
        return leaf.ctx.metrics()
    assert leaf.ctx.calibration is not None
    return compute_metrics(leaf.ctx.segmentation(), leaf.ctx.calibration, leaf.ctx.params.plausibility, source)


@register_node(NodeKind.ACTION, name="Recenter")
class RecenterAction(PrimitiveAction):
    """Recenter: grasp the bag centre, lift, move it to the workspace centre. Not counted by the budget."""

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {"lift_height": _height(P.recenter.lift_height)}

    def make_primitive(self) -> Primitive:  # noqa: D102
        seg = self.ctx.segmentation()
        return Recenter(point=grasping.bag_centre(seg), lift_height=self.get_input("lift_height"))


@register_node(NodeKind.ACTION, name="Rotate")
class RotateAction(PrimitiveAction):
    """Rotate about z at the bag centre.

    ``align_minor_axis`` (Stage 2) turns the opening's minor axis onto the image's
    horizontal axis (with ``source: bag``, the minor axis of the whole bag's hull: AB-P);
    ``random`` (data collection) samples the grasp on the bag and gamma uniformly in [-pi, pi].
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "mode": ParamInfo(str, default_value="align_minor_axis", choices=("align_minor_axis", "random")),
        "lift_height": _height(P.rotate.lift_height),
        "source": _source("whose minor axis is aligned (align_minor_axis)"),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        seg, h = self.ctx.segmentation(), self.get_input("lift_height")
        if self.get_input("mode") == "random":
            gamma = float(self.ctx.rng.uniform(-math.pi, math.pi))
            return Rotate(point=grasping.sample_on_bag(seg, self.ctx.rng), gamma=gamma, lift_height=h)
        gamma = grasping.rotation_to_align_minor_axis(_opening(self), self.ctx.camera)
        return Rotate(point=grasping.bag_centre(seg), gamma=gamma, lift_height=h)

    def regrasp(self, primitive: Primitive, missed: Sequence[Pixel]) -> Primitive:
        """The same rotation grasped elsewhere on the bag (the data-collection rule: uniformly on it)."""
        point = grasping.sample_on_bag(self.ctx.segmentation(), self.ctx.rng, missed, self.regrasp_px())
        return dataclasses.replace(primitive, point=point)


@register_node(NodeKind.ACTION, name="Shake")
class ShakeAction(PrimitiveAction):
    """Shake: grasp a handle centre (else a boundary point), lift, k_s wrist shakes, swing down."""

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "grasp": _grasp("handle_or_boundary", "boundary"),
        "repetitions": ParamInfo(int, default_value=P.shake.repetitions, minimum=1, maximum=20, description="k_s."),
        "amplitude": _angle(P.shake.amplitude, "Wrist amplitude l."),
        "frequency": ParamInfo(float, default_value=P.shake.frequency, minimum=0.05, maximum=3.0, unit="Hz"),
        "lift_height": _height(P.shake.lift_height),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        seg, rng = self.ctx.segmentation(), self.ctx.rng
        point = (
            grasping.shake_point(seg, rng)
            if self.get_input("grasp") == "handle_or_boundary"
            else grasping.sample_on_boundary(seg, rng)
        )
        return Shake(
            point=point,
            repetitions=self.get_input("repetitions"),
            amplitude=self.get_input("amplitude"),
            frequency=self.get_input("frequency"),
            lift_height=self.get_input("lift_height"),
        )

    def regrasp(self, primitive: Primitive, missed: Sequence[Pixel]) -> Primitive:
        """A boundary point instead (the rule without a handle), away from the grasps that missed."""
        point = grasping.sample_on_boundary(self.ctx.segmentation(), self.ctx.rng, missed, self.regrasp_px())
        return dataclasses.replace(primitive, point=point)


@register_node(NodeKind.ACTION, name="Fold")
class FoldAction(PrimitiveAction):
    """Fold: grasp a boundary point, lift, move outward by d, then inward and down (data collection only)."""

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "distance": ParamInfo(float, default_value=P.fold.distance, minimum=0.0, maximum=0.5, unit="m"),
        "lift_height": _height(P.fold.lift_height),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        point = grasping.sample_on_boundary(self.ctx.segmentation(), self.ctx.rng)
        return Fold(point=point, distance=self.get_input("distance"), lift_height=self.get_input("lift_height"))

    def regrasp(self, primitive: Primitive, missed: Sequence[Pixel]) -> Primitive:
        """Another boundary point, away from the grasps that missed."""
        point = grasping.sample_on_boundary(self.ctx.segmentation(), self.ctx.rng, missed, self.regrasp_px())
        return dataclasses.replace(primitive, point=point)


@register_node(NodeKind.ACTION, name="Compress")
class CompressAction(PrimitiveAction):
    """Compress: grasp the bottom centre at angle alpha, lift and press down k_c times."""

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "grasp": _grasp("bottom", "uniform"),
        "repetitions": ParamInfo(int, default_value=P.compress.repetitions, minimum=1, maximum=20, description="k_c."),
        "pause": ParamInfo(float, default_value=P.compress.pause, minimum=0.0, maximum=10.0, unit="s"),
        "alpha": _angle(P.compress.alpha, "Grasp angle with the horizontal."),
        "lift_height": _height(P.compress.lift_height),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        seg = self.ctx.segmentation()
        point = (
            grasping.compress_point(seg)
            if self.get_input("grasp") == "bottom"
            else grasping.sample_on_bag(seg, self.ctx.rng)
        )
        return Compress(
            point=point,
            repetitions=self.get_input("repetitions"),
            pause=self.get_input("pause"),
            alpha=self.get_input("alpha"),
            lift_height=self.get_input("lift_height"),
        )

    def regrasp(self, primitive: Primitive, missed: Sequence[Pixel]) -> Primitive:
        """The bottom's walk toward the bag centre goes on past the grasps that missed (``uniform``: another sample)."""
        seg, px = self.ctx.segmentation(), self.regrasp_px()
        if self.get_input("grasp") == "bottom":
            point = grasping.compress_point(seg, avoid=missed, avoid_px=px)
        else:
            point = grasping.sample_on_bag(seg, self.ctx.rng, missed, px)
        return dataclasses.replace(primitive, point=point)


@register_node(NodeKind.ACTION, name="Flip")
class FlipAction(PrimitiveAction):
    """Flip: grasp the left and right ends of the bag, lift, rotate both grippers 180 deg, place."""

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "alpha": _angle(P.flip.alpha, "Grasp angle with the horizontal."),
        "lift_height": _height(P.flip.lift_height),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        left, right = grasping.flip_points(self.ctx.segmentation())
        return Flip(left=left, right=right, alpha=self.get_input("alpha"), lift_height=self.get_input("lift_height"))


@register_node(NodeKind.ACTION, name="Dilate")
class DilateAction(PrimitiveAction):
    """Dilate: both grippers at the opening centre, spread apart along theta by d each (Stage 2).

    ``start: rim`` starts at the opening centre, the rim hull's centroid (AutoBag);
    ``start: bag_centre`` at the bag's centre (:func:`~autobag_bt.perception.grasping.bag_centre`),
    which needs no rim (AB-P).
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "alpha": _angle(P.dilate.alpha, "Gripper angle with the horizontal."),
        "theta": _angle(P.dilate.theta, "Spread direction in the table plane."),
        "distance": ParamInfo(float, default_value=P.dilate.distance, minimum=0.0, maximum=0.3, unit="m"),
        "torque_limit": ParamInfo(float, default_value=P.dilate.torque_limit, minimum=0.0, maximum=5.0, unit="N m"),
        "offset": ParamInfo(float, default_value=P.dilate.offset, minimum=0.0, maximum=0.1, unit="m"),
        "start": ParamInfo(
            str,
            default_value="rim",
            choices=("rim", "bag_centre"),
            description="Where the grippers start: the rim hull's centre (AutoBag) or the bag's centre (AB-P).",
        ),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        offset_px = self.ctx.metres_to_pixels(self.get_input("offset"))
        seg = self.ctx.segmentation()
        centre = grasping.bag_centre(seg) if self.get_input("start") == "bag_centre" else None
        left, right = grasping.dilate_points(seg, self.ctx.metrics(), offset_px, centre=centre)
        return Dilate(
            left=left,
            right=right,
            alpha=self.get_input("alpha"),
            theta=self.get_input("theta"),
            distance=self.get_input("distance"),
            torque_limit=self.get_input("torque_limit"),
        )


@register_node(NodeKind.ACTION, name="PinPull")
class PinPullAction(PrimitiveAction):
    """Pin-Pull: pin one handle (or bag end), grasp the other with ``pull_arm`` and lift to h.

    ``aim: side_opening`` (the Side Ins. baseline) takes the Supplement's points instead
    (:func:`~autobag_bt.perception.grasping.side_opening`): the pin at the centre of the rim
    part farther from the bag centre, the pull midway between the centre of the closer
    rim part and the bag centre, to pin the bottom layer and lift the top one.

    The paper's points (:func:`~autobag_bt.perception.grasping.pin_pull_points`): both handle
    centres, or the bag's two ends when fewer than two handles are in view. After the
    first Pin-Pull its gripper hides the handle it holds; when the backend reports that
    the other gripper holds the bag, a lone handle in view is the free one and is pulled
    instead of a bag end (which may lie beside the held gripper), and the holding gripper
    pins by holding (no pin point: it does not move, so its point is not checked either).
    A point out of the workspace's reach (the bag pushed to or over the table's edge)
    moves in, on the bag and at most halfway, until it is within reach
    (:func:`~autobag_bt.perception.grasping.first_reachable`): the pull point toward the pin point
    (toward the bag's centre when the other gripper holds), then the pin point toward the
    pull point; a handle's reachable part holds the bag as well as its centre. A pin point
    with nothing within reach on the way is left out and the pull goes unpinned (the bag
    in a corner of the table): a lift without the pin's stretch, where refusing it would
    end the trial without one. If ``pull_arm`` already holds the bag
    (a retried lift whose second pull failed without homing), nothing is sent and the
    leaf succeeds.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "pull_arm": ParamInfo(str, default_value="left", choices=("left", "right"), description="Arm that pulls."),
        "height": _height(P.pin_pull.height, "Pull height h."),
        "torque_limit": ParamInfo(float, default_value=P.pin_pull.torque_limit, minimum=0.0, maximum=5.0, unit="N m"),
        "aim": ParamInfo(
            str,
            default_value="handles",
            choices=("handles", "side_opening"),
            description="Points: the handles (or bag ends) to lift by (AutoBag), or a sideways "
            "opening's layers to part (Side Ins.: pin the far rim, pull between the near rim and the bag centre).",
        ),
    }

    def satisfied(self) -> str | None:  # noqa: D102
        arm = Arm(self.get_input("pull_arm"))
        return f"the {arm.value} gripper already holds the bag" if arm in self.ctx.holding() else None

    def make_primitive(self) -> Primitive:  # noqa: D102
        seg = self.ctx.segmentation()
        arm = Arm(self.get_input("pull_arm"))
        holding = arm.other in self.ctx.holding()
        if self.get_input("aim") == "side_opening":
            side = grasping.side_opening(seg)
            pull, pin = side.pull, side.pin
        else:
            pts = grasping.pin_pull_points(seg)
            pull, pin = (pts.left_point, pts.right_point) if arm is Arm.LEFT else (pts.right_point, pts.left_point)
            if holding and pts.source != "handles":
                free = grasping.visible_handles(seg)
                if free:
                    pull = free[0].centre
        ws, camera, bag = self.ctx.backend.workspace, self.ctx.camera, seg.bag

        def in_reach(p: Pixel) -> bool:
            return ws.contains(*camera.pixel_to_table(p))

        def reachable(p: Pixel) -> bool:
            return grasping.on_mask(bag, p) and in_reach(p)

        # A pull point beyond reach (the bag pushed to the table's edge) is taken in toward
        # the other end, or the bag's centre when the other gripper holds; then a pin point
        # off the bag or beyond reach toward the pull. A pin beyond reach with no reachable
        # point on the way is left out: the pull alone (refused, there would be no lift).
        if not in_reach(pull):
            inward = grasping.bag_centre(seg) if holding else pin
            pull = grasping.first_reachable(pull, inward, reachable) or pull
        pin_point: Pixel | None = None
        if not holding:
            pin_point = grasping.first_reachable(pin, pull, reachable)
            if pin_point is None and in_reach(pin):
                pin_point = pin  # in reach but off the bag all the way: the paper's point as it is
        return PinPull(
            pin=pin_point,
            pull=pull,
            pull_arm=arm,
            height=self.get_input("height"),
            torque_limit=self.get_input("torque_limit"),
        )


@register_node(NodeKind.ACTION, name="InsertObjects")
class InsertObjectsAction(PrimitiveAction):
    """Insert objects: split the rim hull into one region per object and drop each at its region's centre.

    With ``source: bag`` (AB-P) the regions are cut from the whole bag's hull.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "count": ParamInfo(int, default_value=P.protocol.objects, minimum=1, maximum=4, description="Objects."),
        "release_height": _height(P.insert.release_height, "Release height."),
        "source": _source("split into the objects' regions"),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        targets = grasping.insertion_targets(_opening(self), self.get_input("count"))
        return InsertObjects(targets=tuple(targets), release_height=self.get_input("release_height"))


@register_node(NodeKind.ACTION, name="InsertNextObject")
class InsertNextObjectAction(PrimitiveAction):
    """Insert the next object, aimed from the current frame; under a Repeat, one object per action.

    The closed-loop form of InsertObjects: the regions are the same (the rim hull cut into
    ``count`` slabs along its major axis), but each object's is cut from the frame seen
    just before it goes in, so it follows the opening when an earlier object has pushed
    the bag (docs/metrics.md, "Insert objects"). Object ``k`` is the ``k``-th known pose (``k``
    the objects this leaf has inserted since ``setup``); the first takes region 0 and each
    later one the region farthest from where the earlier ones went in, carried with the
    opening (:func:`~autobag_bt.perception.grasping.next_insertion_target`). A primitive that does
    not end done leaves ``k`` as it was. With all ``count`` inserted there is nothing to do.
    With ``source: bag`` (AB-P) the regions are cut from the whole bag's hull.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "count": ParamInfo(
            int, default_value=P.protocol.objects, minimum=1, maximum=4, description="Objects sharing the opening."
        ),
        "release_height": _height(P.insert.release_height, "Release height."),
        "source": _source("split into the objects' regions"),
    }

    def __init__(self, name: str = "", **kwargs: Any) -> None:
        super().__init__(name=name, **kwargs)
        self.taken: list[Pixel] = []
        self._aim: Pixel | None = None

    @property
    def inserted(self) -> int:
        """Objects this leaf has inserted (primitives that ended done) since ``setup``."""
        return len(self.taken)

    def setup(self, **kwargs: Any) -> None:
        """Take the context; no object inserted yet."""
        super().setup(**kwargs)
        self.taken = []

    def satisfied(self) -> str | None:  # noqa: D102
        count = self.get_input("count")
        return f"all {count} objects inserted" if self.inserted >= count else None

    def make_primitive(self) -> Primitive:  # noqa: D102
        m = _opening(self)
        target = grasping.next_insertion_target(m, self.get_input("count"), self.taken)
        self._aim = grasping.insertion_offset(m, target)
        return InsertObjects(
            targets=(target,), release_height=self.get_input("release_height"), first_object=self.inserted
        )

    def update(self) -> Status:
        """Poll the primitive; a done one moves on to the next object."""
        status = super().update()
        if status == Status.SUCCESS and self.handle is not None and self._aim is not None:
            self.taken.append(self._aim)
            self._aim = None
        return status


@register_node(NodeKind.ACTION, name="Lift")
class LiftAction(PrimitiveAction):
    """Lift: raise both grippers (holding the handles after Pin-Pull) to the lift height."""

    reads_perception = False

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {"height": _height(P.lift.height, "Final height.")}

    def make_primitive(self) -> Primitive:  # noqa: D102
        return Lift(height=self.get_input("height"))


class _OnePerAction(PrimitiveAction):
    """An insertion that takes one object per action under a Repeat: object ``k`` is the ``k``-th done."""

    def __init__(self, name: str = "", **kwargs: Any) -> None:
        super().__init__(name=name, **kwargs)
        self.inserted = 0

    def setup(self, **kwargs: Any) -> None:
        """Take the context; no object inserted yet."""
        super().setup(**kwargs)
        self.inserted = 0

    def satisfied(self) -> str | None:
        count = self.get_input("count")
        return f"all {count} objects inserted" if self.inserted >= count else None

    def update(self) -> Status:
        """Poll the primitive; a done one moves on to the next object."""
        status = super().update()
        if status == Status.SUCCESS and self._done_already is None and self.handle is not None:
            self.inserted += 1
        return status


def _count_port(doc: str) -> ParamInfo:
    return ParamInfo(int, default_value=P.protocol.objects, minimum=1, maximum=4, description=doc)


@register_node(NodeKind.ACTION, name="SideInsert")
class SideInsertAction(_OnePerAction):
    """Side insertion (Side Ins. baseline): push the next object in level through a sideways opening.

    After ``PinPull`` with ``aim: side_opening``, whose gripper keeps the top layer up. The
    entry point and direction come from the frame
    (:func:`~autobag_bt.perception.grasping.side_insertion_target`): the rim cut across the
    direction in (rim centroid to bag centre) into ``count`` slabs, object ``k`` through
    slab ``k``. Sent whether or not the layers parted: the overhead camera cannot tell.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "count": _count_port("Objects sharing the opening."),
        "height": _height(P.side_insert.height, "Height of the object's axis during the push."),
        "standoff": ParamInfo(float, default_value=P.side_insert.standoff, minimum=0.0, maximum=0.3, unit="m"),
        "depth": ParamInfo(float, default_value=P.side_insert.depth, minimum=0.01, maximum=0.4, unit="m"),
        "push_resist": ParamInfo(float, default_value=P.side_insert.push_resist, minimum=0.1, maximum=50.0, unit="N"),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        entry, toward = grasping.side_insertion_target(self.ctx.segmentation(), self.get_input("count"), self.inserted)
        return SideInsert(
            entry=entry,
            toward=toward,
            first_object=self.inserted,
            height=self.get_input("height"),
            standoff=self.get_input("standoff"),
            depth=self.get_input("depth"),
            push_resist=self.get_input("push_resist"),
        )


@register_node(NodeKind.ACTION, name="HandleFling")
class HandleFlingAction(PrimitiveAction):
    """Handles baseline: grasp both handles, lift into midair, shake left-right, fling vertically; keep holding.

    The grasp points are Pin-Pull's (:func:`~autobag_bt.perception.grasping.pin_pull_points`):
    the two handle centres, or the bag's two ends when fewer than two handles are in view.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "shake_repetitions": ParamInfo(
            int, default_value=P.handle_fling.shake_repetitions, minimum=0, maximum=20, description="Shakes."
        ),
        "fling_repetitions": ParamInfo(
            int, default_value=P.handle_fling.fling_repetitions, minimum=0, maximum=20, description="Flings."
        ),
        "lift_height": _height(P.handle_fling.lift_height),
        "shake_amplitude": ParamInfo(
            float, default_value=P.handle_fling.shake_amplitude, minimum=0.0, maximum=0.3, unit="m"
        ),
        "shake_frequency": ParamInfo(
            float, default_value=P.handle_fling.shake_frequency, minimum=0.05, maximum=3.0, unit="Hz"
        ),
        "fling_amplitude": ParamInfo(
            float, default_value=P.handle_fling.fling_amplitude, minimum=0.0, maximum=0.3, unit="m"
        ),
        "fling_frequency": ParamInfo(
            float, default_value=P.handle_fling.fling_frequency, minimum=0.05, maximum=3.0, unit="Hz"
        ),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        pts = grasping.pin_pull_points(self.ctx.segmentation())
        return HandleFling(
            left=pts.left_point,
            right=pts.right_point,
            **{name: self.get_input(name) for name in self.INPUT_PORTS},
        )


@register_node(NodeKind.ACTION, name="HeldInsert")
class HeldInsertAction(_OnePerAction):
    """Handles baseline: ``release_arm`` lets go of its handle and drops the next object into the opening's centre.

    The other gripper keeps holding the bag. The target is the centre of the estimated
    opening (the rim hull's centroid) of the frame seen just before; one object per action
    under a Repeat, each aimed from a fresh frame.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "count": _count_port("Objects to insert."),
        "release_arm": ParamInfo(
            str, default_value="right", choices=("right", "left"), description="Arm that lets go and inserts."
        ),
        "release_clearance": ParamInfo(
            float, default_value=P.held_insert.release_clearance, minimum=0.0, maximum=0.3, unit="m"
        ),
        "carry_height": _height(P.held_insert.carry_height, "Carry height."),
    }

    def make_primitive(self) -> Primitive:  # noqa: D102
        (target,) = grasping.insertion_targets(self.ctx.metrics(), 1)
        return HeldInsert(
            target=target,
            release_arm=Arm(self.get_input("release_arm")),
            first_object=self.inserted,
            release_clearance=self.get_input("release_clearance"),
            carry_height=self.get_input("carry_height"),
        )
