"""Typed motion primitives: one definition per primitive of the paper.

A primitive is a value: its type ``m`` and its parameters ``phi_m`` (Method, Action
Primitives). Grasp points are pixels of the overhead image, as in the paper; grasps
happen at table height. Defaults come from :data:`autobag_bt.params.PAPER`.

Each primitive can list the table-frame points its grippers visit
(:meth:`Primitive.reach`), which is what :mod:`autobag_bt.robot.workspace` checks before any
backend sees the command.
"""

from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Protocol

import numpy as np

from autobag_bt.params import PAPER

Pixel = tuple[float, float]
"""An image point ``(u, v)``: column, row."""


class PixelToTable(Protocol):
    """A pixel-to-table-plane mapping (:class:`autobag_bt.robot.camera.CameraModel` is one)."""

    def pixel_to_table(self, uv: tuple[float, float]) -> np.ndarray:
        """Table point ``(x, y)`` in metres of an image pixel ``(u, v)``."""
        ...


class Arm(str, enum.Enum):
    """Which gripper."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def other(self) -> Arm:
        """The other gripper."""
        return Arm.RIGHT if self is Arm.LEFT else Arm.LEFT


@dataclass(frozen=True)
class Primitive:
    """Base of all primitives.

    Attributes:
        kind: Paper name of the primitive, e.g. ``"Shake"``.
        counts_toward_budget: Whether the action budget counts it (Recenter does not).
        inserts_objects: Whether it puts objects into the bag: the trial has then
            "proceeded to insertion" (the paper's Open Bag) and #Placed is counted after it.

    """

    kind: ClassVar[str] = "Primitive"
    counts_toward_budget: ClassVar[bool] = True
    inserts_objects: ClassVar[bool] = False

    def grasp_pixels(self) -> list[Pixel]:
        """The image points the grippers grasp or touch first."""
        raise NotImplementedError

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:
        """Table-frame points ``(x, y, z)`` in metres the grippers pass through.

        Args:
            camera: Pixel-to-table mapping.

        Returns:
            Points to check against the workspace.

        """
        return [(*_xy(camera, p), 0.0) for p in self.grasp_pixels()]

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form for run logs: ``{"kind": ..., **parameters}``."""
        d = asdict(self)
        return {"kind": self.kind, **{k: _plain(v) for k, v in d.items()}}


def _plain(v: Any) -> Any:
    if isinstance(v, enum.Enum):
        return v.value
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _xy(camera: PixelToTable, p: Pixel) -> tuple[float, float]:
    x, y = camera.pixel_to_table(p)
    return float(x), float(y)


def _lifted(camera: PixelToTable, p: Pixel, height: float) -> list[tuple[float, float, float]]:
    x, y = _xy(camera, p)
    return [(x, y, 0.0), (x, y, height)]


@dataclass(frozen=True)
class Recenter(Primitive):
    """Recenter (x, y): grasp, lift, translate to the workspace centre (0, 0), place."""

    kind: ClassVar[str] = "Recenter"
    counts_toward_budget: ClassVar[bool] = False
    point: Pixel
    lift_height: float = PAPER.recenter.lift_height

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.point]

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        return [*_lifted(camera, self.point, self.lift_height), (0.0, 0.0, self.lift_height), (0.0, 0.0, 0.0)]


@dataclass(frozen=True)
class Rotate(Primitive):
    """Rotate (x, y, alpha, beta, gamma): grasp, lift, rotate the gripper, place.

    Euler angles in radians; AutoBag uses only gamma (about z) to bring the opening's
    minor axis onto the image's horizontal axis.
    """

    kind: ClassVar[str] = "Rotate"
    point: Pixel
    alpha: float = 0.0
    beta: float = 0.0
    gamma: float = 0.0
    lift_height: float = PAPER.rotate.lift_height

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.point]

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        return _lifted(camera, self.point, self.lift_height)


@dataclass(frozen=True)
class Shake(Primitive):
    """Shake (x, y, k_s, l, f): grasp, lift, k_s wrist shakes of amplitude l at f Hz, swing down."""

    kind: ClassVar[str] = "Shake"
    point: Pixel
    repetitions: int = PAPER.shake.repetitions
    amplitude: float = PAPER.shake.amplitude
    frequency: float = PAPER.shake.frequency
    lift_height: float = PAPER.shake.lift_height

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.point]

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        return _lifted(camera, self.point, self.lift_height)


@dataclass(frozen=True)
class Fold(Primitive):
    """Fold (x, y, d): grasp, lift, move outward by d, then inward and down.

    "Outward" is away from the workspace centre through the grasp point.
    """

    kind: ClassVar[str] = "Fold"
    point: Pixel
    distance: float = PAPER.fold.distance
    lift_height: float = PAPER.fold.lift_height

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.point]

    def outward(self, camera: PixelToTable) -> tuple[float, float]:
        """Unit vector (table frame) of the outward motion."""
        x, y = _xy(camera, self.point)
        n = math.hypot(x, y)
        return (x / n, y / n) if n > 1e-6 else (1.0, 0.0)

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        x, y = _xy(camera, self.point)
        ox, oy = self.outward(camera)
        out = (x + ox * self.distance, y + oy * self.distance, self.lift_height)
        return [*_lifted(camera, self.point, self.lift_height), out]


@dataclass(frozen=True)
class Compress(Primitive):
    """Compress (x, y, k_c): grasp at angle alpha, lift, press down to the table, k_c times."""

    kind: ClassVar[str] = "Compress"
    point: Pixel
    repetitions: int = PAPER.compress.repetitions
    pause: float = PAPER.compress.pause
    alpha: float = PAPER.compress.alpha
    lift_height: float = PAPER.compress.lift_height

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.point]

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        return _lifted(camera, self.point, self.lift_height)


@dataclass(frozen=True)
class Flip(Primitive):
    """Flip (x_l, y_l, x_r, y_r, alpha): grasp both ends, lift, rotate each gripper 180 deg, place."""

    kind: ClassVar[str] = "Flip"
    left: Pixel
    right: Pixel
    alpha: float = PAPER.flip.alpha
    rotation: float = PAPER.flip.rotation
    lift_height: float = PAPER.flip.lift_height

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.left, self.right]

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        return [*_lifted(camera, self.left, self.lift_height), *_lifted(camera, self.right, self.lift_height)]


@dataclass(frozen=True)
class Dilate(Primitive):
    """Dilate (x_l, y_l, x_r, y_r, alpha, theta, d): spread both grippers apart along theta by d each.

    Each gripper stops at d or when its wrist torque reaches ``torque_limit``. The fingers
    go in at the rim's height, which only the backend knows (from depth), where each pixel
    is seen; a backend whose arms cannot come that close keeps them apart, symmetrically
    about their midpoint, by its own limit and a clearance.
    """

    kind: ClassVar[str] = "Dilate"
    left: Pixel
    right: Pixel
    alpha: float = PAPER.dilate.alpha
    theta: float = PAPER.dilate.theta
    distance: float = PAPER.dilate.distance
    torque_limit: float = PAPER.dilate.torque_limit

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.left, self.right]

    def directions(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Unit table-frame directions (left, right) in which each gripper moves.

        ``theta`` is measured in the table plane from +x; the left gripper moves along
        ``-(cos theta, sin theta)``, the right along ``+``.
        """
        c, s = math.cos(self.theta), math.sin(self.theta)
        return (-c, -s), (c, s)

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        (lx, ly), (rx, ry) = _xy(camera, self.left), _xy(camera, self.right)
        dl, dr = self.directions()
        d = self.distance
        return [
            (lx, ly, 0.0),
            (rx, ry, 0.0),
            (lx + dl[0] * d, ly + dl[1] * d, 0.0),
            (rx + dr[0] * d, ry + dr[1] * d, 0.0),
        ]


@dataclass(frozen=True)
class PinPull(Primitive):
    """Pin-Pull (x_pin, y_pin, x_pull, y_pull): one gripper pins, the other grasps and lifts to h.

    The pulling gripper keeps its grasp afterwards, so two Pin-Pulls leave both handles
    held for :class:`Lift`.

    Attributes:
        pin: Where the other gripper presses the bag onto the table, or ``None``: no pin
            (the other gripper does not move, so no point is sent or checked), either
            because it already holds the bag (the second Pin-Pull) and pins by holding,
            or because no point to pin lies within reach (the pull then goes unpinned).
        pull: Where the pulling gripper grasps.
        pull_arm: The pulling gripper.
        height: Pull height h (m).
        torque_limit: The pull stops at this wrist torque (N m).

    """

    kind: ClassVar[str] = "PinPull"
    pin: Pixel | None
    pull: Pixel
    pull_arm: Arm = Arm.LEFT
    height: float = PAPER.pin_pull.height
    torque_limit: float = PAPER.pin_pull.torque_limit

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.pull] if self.pin is None else [self.pin, self.pull]

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        pin = [] if self.pin is None else [(*_xy(camera, self.pin), 0.0)]
        return [*pin, *_lifted(camera, self.pull, self.height)]


@dataclass(frozen=True)
class InsertObjects(Primitive):
    """Insert objects: grasp each object at its known pose, release it over its target pixel.

    Attributes:
        targets: One release point per object, inside the estimated opening.
        release_height: Height (m) of release above the table.
        first_object: Index (into the known object poses) of the object ``targets[0]``
            takes; ``targets[k]`` takes object ``first_object + k``. A tree that inserts
            one object per action, each aimed from a fresh frame, sends ``first_object=k``
            with one target.

    Raises:
        ValueError: If ``first_object`` is negative.

    """

    kind: ClassVar[str] = "InsertObjects"
    inserts_objects: ClassVar[bool] = True
    targets: tuple[Pixel, ...] = field(default_factory=tuple)
    release_height: float = PAPER.insert.release_height
    first_object: int = 0

    def __post_init__(self) -> None:
        if self.first_object < 0:
            raise ValueError(f"InsertObjects: first_object must be >= 0, got {self.first_object}")

    @property
    def objects(self) -> range:
        """Indices of the objects this insertion takes, one per target."""
        return range(self.first_object, self.first_object + len(self.targets))

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return list(self.targets)

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        return [(*_xy(camera, p), self.release_height) for p in self.targets]


def _check_finite(kind: str, **values: float) -> None:
    for name, v in values.items():
        if not math.isfinite(v):
            raise ValueError(f"{kind}: {name} must be finite, got {v}")


def _check_count(kind: str, name: str, n: int, most: int) -> None:
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= most:
        raise ValueError(f"{kind}: {name} must be a whole number in [0, {most}], got {n!r}")


@dataclass(frozen=True)
class SideInsert(Primitive):
    """Side insertion (the "Side Ins." baseline, Supplement): push one object in through a sideways opening.

    A free gripper grasps the object at its known pose, turns it level, its axis pointing
    from ``entry`` toward ``toward``, and pushes it in at ``height`` from ``standoff``
    outside the entry to ``depth`` past it (or until the film pushes back with
    ``push_resist``), then lets go and draws back. Meant to follow a Pin-Pull that holds the
    top layer up (``aim: side_opening``), whose gripper keeps holding; the overhead camera
    cannot see whether the layers parted, so the push goes in regardless, as in the paper.

    Attributes:
        entry: Where the object crosses the rim (a rim pixel of the overhead frame).
        toward: The point the push heads for (the bag's centre).
        first_object: Index of the object (into the known object poses) that goes in.
        height: Height (m) of the object's axis during the push.
        standoff: Distance (m) outside ``entry`` where the object's front starts.
        depth: Distance (m) past ``entry`` the object's front is pushed to.
        push_resist: Film push (N) on the object at which the push stops.

    Raises:
        ValueError: On a negative ``first_object``, a non-positive height, depth or
            resistance, a negative standoff, or a number that is not finite.

    """

    kind: ClassVar[str] = "SideInsert"
    inserts_objects: ClassVar[bool] = True
    entry: Pixel
    toward: Pixel
    first_object: int = 0
    height: float = PAPER.side_insert.height
    standoff: float = PAPER.side_insert.standoff
    depth: float = PAPER.side_insert.depth
    push_resist: float = PAPER.side_insert.push_resist

    def __post_init__(self) -> None:
        k = self.kind
        _check_finite(k, height=self.height, standoff=self.standoff, depth=self.depth, push_resist=self.push_resist)
        _check_finite(k, **{f"entry[{i}]": v for i, v in enumerate(self.entry)})
        _check_finite(k, **{f"toward[{i}]": v for i, v in enumerate(self.toward)})
        if self.first_object < 0:
            raise ValueError(f"{k}: first_object must be >= 0, got {self.first_object}")
        if self.height <= 0 or self.depth <= 0 or self.push_resist <= 0:
            raise ValueError(
                f"{k}: height, depth and push_resist must be > 0, got {self.height}, {self.depth}, {self.push_resist}"
            )
        if self.standoff < 0:
            raise ValueError(f"{k}: standoff must be >= 0, got {self.standoff}")

    @property
    def objects(self) -> range:
        """Index of the object this insertion takes."""
        return range(self.first_object, self.first_object + 1)

    def direction(self, camera: PixelToTable) -> tuple[float, float] | None:
        """Unit table-frame direction of the push (entry toward ``toward``), or ``None`` where they coincide."""
        (ex, ey), (tx, ty) = _xy(camera, self.entry), _xy(camera, self.toward)
        n = math.hypot(tx - ex, ty - ey)
        return ((tx - ex) / n, (ty - ey) / n) if n > 1e-6 else None

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.entry]

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:
        """The path of the object's front: from ``standoff`` outside the entry to ``depth`` past it, at ``height``.

        The gripper is behind the object by the object's length, which only the backend knows.
        """
        ex, ey = _xy(camera, self.entry)
        d = self.direction(camera)
        if d is None:
            return [(ex, ey, self.height)]
        s, h = self.standoff, self.height
        return [(ex - d[0] * s, ey - d[1] * s, h), (ex, ey, h), (ex + d[0] * self.depth, ey + d[1] * self.depth, h)]


@dataclass(frozen=True)
class HandleFling(Primitive):
    """Grasp both handles, lift the bag into midair, shake it left-right, fling it up and down (the "Handles" baseline).

    Both grippers grasp (left at ``left``, right at ``right``), rise to ``lift_height``,
    move together ``shake_repetitions`` times along the table's x by +-``shake_amplitude``
    at ``shake_frequency``, then ``fling_repetitions`` times in z by +-``fling_amplitude``
    at ``fling_frequency``, and keep holding the bag in midair (Supplement).

    Attributes:
        left: The left gripper's grasp point (a handle centre).
        right: The right gripper's grasp point.
        shake_repetitions: Horizontal shakes (the paper's 2).
        fling_repetitions: Vertical flings (the paper's 3).
        lift_height: Height (m) the grippers hold the bag at.
        shake_amplitude: Half-stroke (m) of a shake.
        shake_frequency: Shakes a second (Hz).
        fling_amplitude: Half-stroke (m) of a fling.
        fling_frequency: Flings a second (Hz).

    Raises:
        ValueError: On repetitions outside [0, 20], negative amplitudes, non-positive
            frequencies, a fling reaching the table (``fling_amplitude >= lift_height``),
            or a number that is not finite.

    """

    kind: ClassVar[str] = "HandleFling"
    left: Pixel
    right: Pixel
    shake_repetitions: int = PAPER.handle_fling.shake_repetitions
    fling_repetitions: int = PAPER.handle_fling.fling_repetitions
    lift_height: float = PAPER.handle_fling.lift_height
    shake_amplitude: float = PAPER.handle_fling.shake_amplitude
    shake_frequency: float = PAPER.handle_fling.shake_frequency
    fling_amplitude: float = PAPER.handle_fling.fling_amplitude
    fling_frequency: float = PAPER.handle_fling.fling_frequency

    def __post_init__(self) -> None:
        k = self.kind
        _check_count(k, "shake_repetitions", self.shake_repetitions, 20)
        _check_count(k, "fling_repetitions", self.fling_repetitions, 20)
        _check_finite(
            k,
            lift_height=self.lift_height,
            shake_amplitude=self.shake_amplitude,
            shake_frequency=self.shake_frequency,
            fling_amplitude=self.fling_amplitude,
            fling_frequency=self.fling_frequency,
        )
        if self.shake_amplitude < 0 or self.fling_amplitude < 0:
            raise ValueError(f"{k}: amplitudes must be >= 0, got {self.shake_amplitude}, {self.fling_amplitude}")
        if self.shake_frequency <= 0 or self.fling_frequency <= 0:
            raise ValueError(f"{k}: frequencies must be > 0, got {self.shake_frequency}, {self.fling_frequency}")
        if self.fling_amplitude >= self.lift_height:
            raise ValueError(
                f"{k}: fling_amplitude {self.fling_amplitude} m would take the grippers to the table "
                f"from lift_height {self.lift_height} m"
            )

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.left, self.right]

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:
        """Both grasps, and for each gripper the ends of its shake and its fling strokes."""
        pts: list[tuple[float, float, float]] = []
        h, a, f = self.lift_height, self.shake_amplitude, self.fling_amplitude
        for p in (self.left, self.right):
            x, y = _xy(camera, p)
            pts += [(x, y, 0.0), (x - a, y, h), (x + a, y, h), (x, y, h + f), (x, y, h - f)]
        return pts


@dataclass(frozen=True)
class HeldInsert(Primitive):
    """Insert one object while the other gripper holds the bag (the "Handles" baseline, Supplement).

    ``release_arm`` lets go of the bag if it holds it, grasps object ``first_object`` at its
    known pose, carries it at ``carry_height`` over ``target`` (the centre of the
    estimated opening) and lets it go ``release_clearance`` above the rim's top there (the
    rim's height is read from depth by the backend, as for Dilate). The other gripper keeps
    holding the bag throughout.

    Attributes:
        target: The release point (pixel), the centre of the estimated opening.
        release_arm: The gripper that lets go of its handle and carries the object (the paper's right).
        first_object: Index of the object (into the known object poses) that goes in.
        release_clearance: Height (m) of the object's bottom above the rim's top at release.
        carry_height: Height (m) of the carrying gripper on its way to the opening.

    Raises:
        ValueError: On a negative ``first_object``, a negative clearance, a non-positive
            carry height, or a number that is not finite.

    """

    kind: ClassVar[str] = "HeldInsert"
    inserts_objects: ClassVar[bool] = True
    target: Pixel
    release_arm: Arm = Arm.RIGHT
    first_object: int = 0
    release_clearance: float = PAPER.held_insert.release_clearance
    carry_height: float = PAPER.held_insert.carry_height

    def __post_init__(self) -> None:
        k = self.kind
        _check_finite(k, release_clearance=self.release_clearance, carry_height=self.carry_height)
        _check_finite(k, **{f"target[{i}]": v for i, v in enumerate(self.target)})
        if self.first_object < 0:
            raise ValueError(f"{k}: first_object must be >= 0, got {self.first_object}")
        if self.release_clearance < 0 or self.carry_height <= 0:
            raise ValueError(
                f"{k}: release_clearance must be >= 0 and carry_height > 0, got "
                f"{self.release_clearance}, {self.carry_height}"
            )
        if not isinstance(self.release_arm, Arm):
            raise ValueError(f"{k}: release_arm must be an Arm, got {self.release_arm!r}")

    @property
    def objects(self) -> range:
        """Index of the object this insertion takes."""
        return range(self.first_object, self.first_object + 1)

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return [self.target]

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:
        """The target at the carry height (the release, lower, is above the rim the backend sees)."""
        return [(*_xy(camera, self.target), self.carry_height)]


@dataclass(frozen=True)
class Lift(Primitive):
    """Lift: raise both (grasping) grippers to ``height``."""

    kind: ClassVar[str] = "Lift"
    height: float = PAPER.lift.height

    def grasp_pixels(self) -> list[Pixel]:  # noqa: D102
        return []

    def reach(self, camera: PixelToTable) -> list[tuple[float, float, float]]:  # noqa: D102
        return [(0.0, 0.0, self.height)]


ALL_PRIMITIVES: tuple[type[Primitive], ...] = (
    Recenter,
    Rotate,
    Shake,
    Fold,
    Compress,
    Flip,
    Dilate,
    PinPull,
    InsertObjects,
    Lift,
    SideInsert,
    HandleFling,
    HeldInsert,
)
"""Every primitive type, in the paper's order; the baselines' (Side Ins., Handles) last."""
