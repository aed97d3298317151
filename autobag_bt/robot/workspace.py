"""Workspace limits, checked before any backend sees a command.

The paper's table is 70 x 90 cm. :meth:`Workspace.check` refuses a primitive whose
grippers would leave the table's footprint (less a margin) or go above the height
limit; the refusal carries the reason, and the command is never sent.
"""

from __future__ import annotations

from dataclasses import dataclass

from autobag_bt.primitives import Primitive
from autobag_bt.robot.camera import CameraModel


@dataclass(frozen=True)
class Workspace:
    """The reachable box above the table, table frame (origin at its centre, z up).

    Attributes:
        width: Table extent along x (m); the paper's 90 cm.
        depth: Table extent along y (m); the paper's 70 cm.
        max_height: Highest gripper position allowed (m above the table).
        margin: Distance (m) kept from the table edges.

    """

    width: float = 0.90
    depth: float = 0.70
    max_height: float = 0.70
    margin: float = 0.01

    def contains(self, x: float, y: float, z: float = 0.0) -> bool:
        """Whether a point is inside the allowed box."""
        return (
            abs(x) <= self.width / 2 - self.margin
            and abs(y) <= self.depth / 2 - self.margin
            and -1e-9 <= z <= self.max_height
        )

    def check(self, primitive: Primitive, camera: CameraModel) -> str | None:
        """Check a primitive against the limits.

        Args:
            primitive: The command.
            camera: Pixel-to-table mapping for its pixel coordinates.

        Returns:
            ``None`` if every point it visits is inside; otherwise the reason, naming the
            first offending point.

        """
        for x, y, z in primitive.reach(camera):
            if not self.contains(x, y, z):
                return (
                    f"{primitive.kind} would reach ({x:+.3f}, {y:+.3f}, {z:.3f}) m, outside the workspace "
                    f"|x| <= {self.width / 2 - self.margin:.3f}, |y| <= {self.depth / 2 - self.margin:.3f}, "
                    f"0 <= z <= {self.max_height:.3f}"
                )
        return None
