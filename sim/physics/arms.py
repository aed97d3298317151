"""Floating parallel-jaw grippers: poses, grasping by what lies between the jaws, wrist sensing.

A :class:`Gripper` is a free body that follows a mocap target through a stiff weld (the
"arm"). It grasps the bag the way a parallel-jaw gripper does: when it closes, the bag
triangles that pass through the volume between its jaws are found, and of each grasped
layer the vertices nearest the jaws' centre (:attr:`GripParams.ties_per_layer`) are
tied to the gripper, each by one ``connect`` constraint of a preallocated pool (a tie
holds a vertex where it was when the jaws closed; docs/sim.md, "Grippers and
grasping"). Nothing between the jaws is a missed grasp; film of both layers between the
jaws is a two-layer grasp, reported as such. A layer whose ties pull
harder than the jaws can hold slips out (:attr:`GripParams.layer_hold_force`); that is
how Pin-Pull sheds an extra layer, and how a heavy bag is dropped.

:class:`ArmModel` is the replaceable kinematic check behind every motion: the floating
model here refuses poses below the table, outside the reach box, or grippers closer
than their bodies allow. A model of a real arm (reachability, joint limits) would
implement the same ``check``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import mujoco
import numpy as np

from sim.physics.scene import FINGER_CONTACT, FINGER_HALF, JAW_OPEN, OBJECT_HEIGHT, WRIST_OFFSET, Scene

ARMS = ("left", "right")
"""Gripper names."""
HOME: dict[str, tuple[float, float, float]] = {"left": (-0.6, 0.0, 0.45), "right": (0.6, 0.0, 0.45)}
"""Home TCP positions (m): beside the table, out of the camera's view."""


def rotation(pos_axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix of ``angle`` (rad) about a unit axis."""
    q = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(pos_axis, dtype=float), float(angle))
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, q)
    return m.reshape(3, 3)


def mat_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=float).ravel())
    return q


def tool_frame(wrist_heading: float, alpha: float = math.pi / 2) -> np.ndarray:
    """Orientation of a gripper whose tool axis makes angle ``alpha`` with the table.

    Args:
        wrist_heading: Direction (rad, from +x in the table plane) from the TCP towards
            the wrist's projection; for a top-down grasp it sets the jaw axis, which is
            perpendicular to it.
        alpha: Angle of the tool axis with the horizontal plane (pi/2: top down).

    Returns:
        3x3 rotation: columns are the gripper's x (jaw axis, horizontal), y, z (tool axis).

    """
    u = np.array([math.cos(wrist_heading), math.sin(wrist_heading), 0.0])
    z = math.cos(alpha) * u + np.array([0.0, 0.0, math.sin(alpha)])
    x = np.array([-math.sin(wrist_heading), math.cos(wrist_heading), 0.0])
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


@dataclass(frozen=True)
class GripParams:
    """How grasps hold.

    Attributes:
        layer_hold_force: Pull (N) a single grasped layer takes before it slips out of the jaws
            (pad-on-film friction on both faces).
        extra_layer_share: With two or more layers in the jaws each is held by film-on-film
            friction on one face: its hold is this fraction of a single layer's. This is how
            Pin-Pull's stretch sheds an accidentally grasped layer.
        slip_time: Time constant (s) of the pull average the slip test uses: jaws slip under
            a sustained pull, not under a one-step impulse of the solver.
        max_ties: Most vertices one grasp ties (the pool size bounds it too).
        ties_per_layer: Most vertices tied in each grasped layer, those nearest the jaws'
            centre. A jaw pad (about 2 x 2 cm) is smaller than a mesh cell (3-4 cm), so a
            pinch holds about one vertex of each layer; tying every vertex in the jaw volume
            clamps a patch several cells wide, and the coarse shell then cannot bend next to
            the jaws, and a bag held by its bottom sticks out from vertical instead of
            hanging (docs/sim.md, "Grippers and grasping").
        jaw_depth: Height (m) above the fingertips from which film ends up between the jaws: the
            fingers (4.4 cm) plus the palm sweeping loose film down as the gripper descends.

    """

    layer_hold_force: float = 8.0
    extra_layer_share: float = 0.2
    slip_time: float = 0.05
    max_ties: int = 16
    ties_per_layer: int = 2
    jaw_depth: float = 0.06


@dataclass
class Grasp:
    """What a closed gripper holds.

    Attributes:
        vertices: Tied bag vertices.
        slots: Equality ids tying them (same order).
        layers: ``(len(vertices),)`` layer index of each vertex: connected patches of the
            grasped triangles; two patches are two layers.

    """

    vertices: np.ndarray
    slots: np.ndarray
    layers: np.ndarray
    pull: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Smoothed net pull (N) on each layer."""

    @property
    def n_layers(self) -> int:
        """Number of separate film patches held."""
        return int(self.layers.max()) + 1 if len(self.layers) else 0


@dataclass
class Gripper:
    """One floating gripper.

    Args:
        name: ``"left"`` or ``"right"``.
        scene: The scene it lives in.
        params: Grip parameters.

    """

    name: str
    scene: Scene
    params: GripParams = field(default_factory=GripParams)
    grasp: Grasp | None = None
    held_object: int | None = None
    closed: bool = False

    def __post_init__(self) -> None:
        self._body = self.scene.gripper_body[self.name]
        self._mocap = self.scene.mocap[self.name]
        self._free_slots = list(self.scene.grasp_eq[self.name])

    # ---------------------------------------------------------------- pose

    @property
    def pos(self) -> np.ndarray:
        """Commanded TCP position (the mocap target)."""
        return self.scene.data.mocap_pos[self._mocap].copy()

    @property
    def rot(self) -> np.ndarray:
        """Commanded orientation (3x3)."""
        m = np.zeros(9)
        mujoco.mju_quat2Mat(m, self.scene.data.mocap_quat[self._mocap])
        return m.reshape(3, 3)

    @property
    def actual_pos(self) -> np.ndarray:
        """Where the gripper body is (it lags its target slightly)."""
        return self.scene.data.xpos[self._body].copy()

    @property
    def actual_rot(self) -> np.ndarray:
        """The gripper body's orientation."""
        return self.scene.data.xmat[self._body].reshape(3, 3).copy()

    @property
    def wrist(self) -> np.ndarray:
        """Commanded wrist point (tool axis, :data:`~sim.physics.scene.WRIST_OFFSET` above the TCP)."""
        return self.pos + self.rot[:, 2] * WRIST_OFFSET

    def set_target(self, pos: np.ndarray, rot: np.ndarray) -> None:
        """Command a TCP pose."""
        d = self.scene.data
        d.mocap_pos[self._mocap] = pos
        d.mocap_quat[self._mocap] = mat_to_quat(rot)

    def drive(self, dt: float) -> None:
        """Put the gripper body on its target, moving at the target's velocity (kinematic drive).

        The body keeps its dofs, so its contacts and ties are solved and measurable, but it
        is not pushed off its path: an arm position-controlled far stiffer than the film.
        """
        m, d = self.scene.model, self.scene.data
        adr = m.jnt_qposadr[m.body_jntadr[self._body]]
        dof = m.body_dofadr[self._body]
        pos = d.mocap_pos[self._mocap]
        quat = d.mocap_quat[self._mocap]
        prev_pos = d.qpos[adr : adr + 3].copy()
        prev_quat = d.qpos[adr + 3 : adr + 7].copy()
        d.qpos[adr : adr + 3] = pos
        d.qpos[adr + 3 : adr + 7] = quat
        d.qvel[dof : dof + 3] = (pos - prev_pos) / dt
        w = np.zeros(3)
        mujoco.mju_subQuat(w, quat, prev_quat)  # body-frame rotation from prev to now
        d.qvel[dof + 3 : dof + 6] = w / dt

    def teleport(self, pos: np.ndarray, rot: np.ndarray) -> None:
        """Put target and body at a pose at once (reset only: no grasp may be held)."""
        self.set_target(pos, rot)
        d, m = self.scene.data, self.scene.model
        adr = m.jnt_qposadr[m.body_jntadr[self._body]]
        d.qpos[adr : adr + 3] = pos
        d.qpos[adr + 3 : adr + 7] = mat_to_quat(rot)
        dof = m.body_dofadr[self._body]
        d.qvel[dof : dof + 6] = 0.0

    # ------------------------------------------------------------ contacts

    def set_finger_contacts(self, on: bool) -> None:
        """Let the fingers touch the bag (pushing, pinning, dilating) or pass through it."""
        ct, ca = FINGER_CONTACT if on else (0, 0)
        m = self.scene.model
        for g in self.scene.fingers[self.name]:
            m.geom_contype[g] = ct
            m.geom_conaffinity[g] = ca
        # The broad phase filters by the per-body union of its geoms' bits, compiled once.
        m.body_contype[self._body] = ct
        m.body_conaffinity[self._body] = ca

    def finger_wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """Total contact force on the fingers and its torque about the wrist (world frame).

        Returns:
            ``(force, torque)``, each ``(3,)``, N and N m: what a wrist force/torque sensor reads.

        """
        wrist = self.actual_pos + self.actual_rot[:, 2] * WRIST_OFFSET
        return self.scene.contact_wrench(self.scene.fingers[self.name], about=wrist)

    # ------------------------------------------------------------ grasping

    def jaw_points(self, points: np.ndarray) -> np.ndarray:
        """``(K,)`` bool: which world points lie in the volume between the jaws."""
        r = self.scene.mesh.spec.radius
        local = (points - self.actual_pos) @ self.actual_rot
        return (
            (np.abs(local[:, 0]) <= JAW_OPEN / 2 + r)
            & (np.abs(local[:, 1]) <= FINGER_HALF[1] + r)
            & (local[:, 2] >= -2 * r - 0.002)
            & (local[:, 2] <= self.params.jaw_depth)
        )

    def close(self) -> Grasp | None:
        """Close the jaws on whatever bag film lies between them.

        Returns:
            The grasp, or ``None`` when the jaws closed on nothing (a missed grasp).

        """
        self.closed = True
        sc = self.scene
        x = sc.positions
        el = sc.mesh.elements
        # Sample each triangle (corners, edge midpoints, centroid, interior points).
        bary = np.array(
            [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.5, 0], [0, 0.5, 0.5], [0.5, 0, 0.5], [1 / 3, 1 / 3, 1 / 3]]
            + [[0.6, 0.2, 0.2], [0.2, 0.6, 0.2], [0.2, 0.2, 0.6]]
        )
        samples = np.einsum("sk,tkd->tsd", bary, x[el])
        inside = self.jaw_points(samples.reshape(-1, 3)).reshape(len(el), len(bary)).any(axis=1)
        tris = np.flatnonzero(inside)
        if len(tris) == 0:
            return None
        verts = np.unique(el[tris])
        # Layers are the connected patches of the film in the jaws; from each, tie the
        # vertices nearest the jaws' centre (the pinch), at most ties_per_layer of them.
        patch = _patches(el[tris], verts)
        centre = self.actual_pos + self.actual_rot[:, 2] * (self.params.jaw_depth / 2)
        dist = np.linalg.norm(x[verts] - centre, axis=1)
        keep = np.concatenate(
            [
                np.flatnonzero(patch == k)[np.argsort(dist[patch == k])[: self.params.ties_per_layer]]
                for k in range(int(patch.max()) + 1)
            ]
        )
        keep = keep[np.argsort(dist[keep])][: min(self.params.max_ties, len(self._free_slots))]
        verts = verts[np.sort(keep)]
        _, layers = np.unique(patch[np.sort(keep)], return_inverse=True)
        slots = np.array([self._free_slots.pop() for _ in verts])
        m, d = sc.model, sc.data
        rot, pos = self.actual_rot, self.actual_pos
        for eq, v in zip(slots, verts, strict=True):
            m.eq_obj2id[eq] = sc.vert_body[v]
            m.eq_data[eq, 0:3] = (x[v] - pos) @ rot
            m.eq_data[eq, 3:6] = 0.0
            d.eq_active[eq] = 1
        self.grasp = Grasp(vertices=verts, slots=slots, layers=layers, pull=np.zeros(int(layers.max()) + 1))
        return self.grasp

    def release_layer(self, layer: int) -> None:
        """Let one grasped layer slip out."""
        g = self.grasp
        if g is None:
            return
        keep = g.layers != layer
        for eq in g.slots[~keep]:
            self.scene.data.eq_active[eq] = 0
            self._free_slots.append(int(eq))
        if keep.any():
            _, relabel = np.unique(g.layers[keep], return_inverse=True)
            left = np.unique(g.layers[keep])
            self.grasp = Grasp(vertices=g.vertices[keep], slots=g.slots[keep], layers=relabel, pull=g.pull[left])
        else:
            self.grasp = None

    def open(self) -> None:
        """Open the jaws: release the bag and any held object."""
        while self.grasp is not None:
            self.release_layer(0)
        if self.held_object is not None:
            self.scene.data.eq_active[self.scene.hold_eq[self.name][self.held_object]] = 0
            self.held_object = None
        self.closed = False

    def tie_vectors(self) -> np.ndarray:
        """``(len(grasp.vertices), 3)`` constraint force of each tie (N, world frame)."""
        g = self.grasp
        if g is None:
            return np.zeros((0, 3))
        d = self.scene.data
        n = d.nefc
        rows = np.flatnonzero(d.efc_type[:n] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        ids = d.efc_id[rows]
        vec = np.zeros((len(g.slots), 3))
        for k, eq in enumerate(g.slots):
            r = rows[ids == eq]
            if len(r) == 3:
                vec[k] = d.efc_force[r]
        return vec

    def pull_force(self) -> float:
        """Magnitude (N) of the net pull of the grasped film on the jaws."""
        return float(np.linalg.norm(self.tie_vectors().sum(axis=0)))

    def held_weight(self) -> float:
        """Weight (N) of film the jaws carry: the ties' downward pull (0 when nothing is held).

        Unlike :meth:`pull_force` it ignores the pull in other directions, which film
        crumpling under the jaws keeps up even when the table carries the bag.
        """
        if self.grasp is None:
            return 0.0
        return -float(self.tie_vectors()[:, 2].sum())  # a tie holding film up pulls the gripper with -z

    def slip(self, dt: float) -> list[int]:
        """Release every layer pulled harder than the jaws hold; return the layers that slipped.

        A layer's pull is its ties' net force on the jaws less any part pushing it in toward
        the palm (film pressed into the jaws buckles there; it is pulled out, not pushed out).

        Args:
            dt: Time since the last call (s), for the pull average.

        """
        g = self.grasp
        if g is None:
            return []
        # The net pull on a layer (ties also pull against each other: that is internal stress).
        # Film pushed into the jaws, toward the palm (a press against the table), buckles
        # between them and does not slip out: only the rest of its force counts.
        vec = self.tie_vectors()
        net = np.stack([vec[g.layers == k].sum(axis=0) for k in range(g.n_layers)])
        palm = self.actual_rot[:, 2]  # the tool's z runs from the fingertips to the wrist
        net -= np.maximum(0.0, net @ palm)[:, None] * palm
        per_layer = np.linalg.norm(net, axis=1)
        g.pull += (per_layer - g.pull) * min(1.0, dt / self.params.slip_time)
        hold = self.params.layer_hold_force * (1.0 if g.n_layers == 1 else self.params.extra_layer_share)
        slipped = [int(k) for k in np.flatnonzero(g.pull > hold)][::-1]
        for k in slipped:
            self.release_layer(k)
        return slipped

    def hold_object(self, index: int) -> None:
        """Weld object ``index`` to the gripper where it is now (the jaws close on it)."""
        sc = self.scene
        m, d = sc.model, sc.data
        eq = sc.hold_eq[self.name][index]
        rot, pos = self.actual_rot, self.actual_pos
        ob = sc.object_body[index]
        rel_pos = (d.xpos[ob] - pos) @ rot
        rel_rot = rot.T @ d.xmat[ob].reshape(3, 3)
        # weld data: anchor on body2 (3), relative position of body2 in body1 (3), relative quat (4), torquescale
        m.eq_data[eq, 0:3] = 0.0
        m.eq_data[eq, 3:6] = rel_pos
        m.eq_data[eq, 6:10] = mat_to_quat(rel_rot)
        m.eq_data[eq, 10] = 1.0
        d.eq_active[eq] = 1
        self.held_object = index
        self.closed = True


def _patches(tris: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Connected-patch label of each of ``verts`` over the triangles ``tris`` (union-find)."""
    parent = {int(v): int(v) for v in np.unique(tris)}

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for t in tris:
        ra, rb, rc = find(int(t[0])), find(int(t[1])), find(int(t[2]))
        parent[rb] = ra
        parent[find(rc)] = ra
    roots = np.array([find(int(v)) for v in verts])
    _, labels = np.unique(roots, return_inverse=True)
    return labels


class ArmModel(Protocol):
    """Kinematic feasibility of gripper poses; replace it to model a real arm."""

    min_tcp_gap: float
    """Closest the two TCPs may come (m)."""

    def check(self, poses: dict[str, tuple[np.ndarray, np.ndarray]]) -> str | None:
        """``None`` if the grippers can be at these TCP poses together, else why not."""
        ...


@dataclass(frozen=True)
class FloatingArms:
    """Floating grippers limited to a reach box, kept above the table and apart.

    Attributes:
        reach: Half extents (x, y) of the box the TCPs may visit (m).
        max_height: Highest TCP (m).
        min_tcp_gap: Closest the two TCPs may come (m): the fingers' widths.
        min_wrist_gap: Closest the two wrists may come (m).

    """

    reach: tuple[float, float] = (0.70, 0.50)
    max_height: float = 0.75
    min_tcp_gap: float = 0.03
    min_wrist_gap: float = 0.06

    def check(self, poses: dict[str, tuple[np.ndarray, np.ndarray]]) -> str | None:  # noqa: D102
        wrists = {}
        for arm, (pos, rot) in poses.items():
            wrist = pos + rot[:, 2] * WRIST_OFFSET
            wrists[arm] = wrist
            if abs(pos[0]) > self.reach[0] or abs(pos[1]) > self.reach[1] or pos[2] > self.max_height:
                return f"{arm} gripper target {np.round(pos, 3).tolist()} is out of reach"
            if pos[2] < -0.005 or wrist[2] < 0.0:
                return f"{arm} gripper would go into the table at {np.round(pos, 3).tolist()}"
        if len(poses) == 2:
            pa, pb = poses["left"][0], poses["right"][0]
            if np.linalg.norm(pa - pb) < self.min_tcp_gap:
                return f"grippers would collide: TCPs {np.linalg.norm(pa - pb):.3f} m apart"
            if np.linalg.norm(wrists["left"] - wrists["right"]) < self.min_wrist_gap:
                return "grippers would collide: wrists too close"
        return None


OBJECT_GRASP_DEPTH = 0.02
"""How far below an object's top its grasp point is (m): the jaws hold the bottle's neck."""
assert OBJECT_GRASP_DEPTH < OBJECT_HEIGHT
