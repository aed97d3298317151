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

    """

    kind: ClassVar[str] = "Primitive"
    counts_toward_budget: ClassVar[bool] = True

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
)
"""Every primitive type, in the paper's order."""
