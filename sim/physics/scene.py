"""The simulated work cell: table, overhead camera, lights, two grippers, objects and the bag.

:func:`build_scene` writes the MJCF for one bag and compiles it; :class:`Scene` holds the
model, the data and every index the rest of :mod:`sim` needs (vertex dofs, gripper
mocap slots, the grasp-constraint pool, object bodies). Frames: the world frame is the
table frame of :mod:`autobag_bt.robot.workspace`: origin at the table-top centre, z up.

Physics settings (``docs/sim.md``, "Solver and contacts"): the ``discrete`` integrator (the
only one MuJoCo 4 accepts for an elastic flex) with the Newton solver; a 10 ms step
(:data:`TIMESTEP`; finer where fingers push the film, :mod:`sim.physics.world`, and while
an object falls into the bag, :mod:`sim.skills.insertion`); passive flex contacts with the
table and the film itself (penalty forces outside the solver), and with moving bodies
solver contacts with a stiff ``solref`` and priority over the objects, so that thin film
holds a dropped 60 g object (the fingers' priority and softer ``solref`` win over the film's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import mujoco
import numpy as np

from autobag_bt.robot.camera import CameraModel
from sim.physics.bag import FILM_MATERIAL, HANDLE_MATERIAL, RIM_MATERIAL, BagMesh, BagSpec, build_mesh, get_bag

OFFSCREEN_SIZE: tuple[int, int] = (1280, 960)
"""(width, height) of the scene's offscreen buffer: the largest frame any camera renders."""
PERCEPTION_RESOLUTION: tuple[int, int] = (160, 120)
"""(width, height) of the frames the perception sees: 6 mm per pixel over a 0.96 x 0.72 m view."""
CAMERA_NAME = "overhead"
"""Name of the overhead camera in the model (the renderer's contract)."""
CAMERA_HEIGHT = 1.5
"""Height (m) of the overhead camera's centre of projection above the table."""
VIEW_DEPTH = 0.72
"""Table extent (m) along y covered by the image height (table 0.70 m plus a margin)."""
TABLE_SIZE = (0.90, 0.70)
"""Table (x, y) extent in metres (the paper's 90 x 70 cm)."""
TIMESTEP = 1e-2
"""Default physics step (s): 10 ms is stable for the film; finer steps where contacts matter."""
OBJECT_POSES: tuple[tuple[float, float], ...] = ((0.39, -0.28), (0.39, 0.28))
"""Known (x, y) table positions of the two spray bottles (table corners, clear of a centred bag)."""
OBJECT_RADIUS = 0.02
"""Spray-bottle radius (m): 2 oz bottles are ~4 cm across."""
OBJECT_HEIGHT = 0.13
"""Spray-bottle height (m)."""
OBJECT_MASS = 0.06
"""Spray-bottle mass (kg)."""
GRASP_SLOTS = 24
"""Connect constraints per gripper available for grasping bag vertices."""

# Collision bits: table 1, bag 2, grippers 4, objects 8.
_TABLE, _BAG, _GRIPPER, _OBJECT = 1, 2, 4, 8
FINGER_CONTACT = (_GRIPPER, _BAG)
"""(contype, conaffinity) of a finger whose contacts with the bag are on (off: (0, 0))."""

FINGER_HALF = (0.006, 0.011, 0.022)
"""Half-sizes (m) of a finger: thickness along the jaw axis, width, length along the tool axis."""
JAW_OPEN = 0.05
"""Opening (m) between the inner faces of open jaws."""
PALM_HALF = (0.045, 0.015, 0.012)
"""Half-sizes (m) of the palm box above the fingers."""


def _print_texture(spec: BagSpec, size: int = 256) -> bytes:
    """PNG bytes of the bag's printed pattern (film colour with the print on top)."""
    base = np.array(spec.colour[:3]) * 255
    ink = np.array(spec.pattern_colour) * 255
    img = np.empty((size, size, 3), dtype=np.uint8)
    img[:] = base.astype(np.uint8)
    ink_c = tuple(int(c) for c in ink[::-1])  # OpenCV is BGR
    if spec.pattern == "stripes":
        for y in range(0, size, 32):
            img[y : y + 10] = ink.astype(np.uint8)
    elif spec.pattern == "dots":
        for y in range(16, size, 48):
            for x in range(16 + (y // 48 % 2) * 24, size, 48):
                cv2.circle(img, (x, y), 9, ink_c, -1)
    elif spec.pattern == "checker":
        yy, xx = np.mgrid[0:size, 0:size]
        img[((yy // 32) + (xx // 32)) % 2 == 1] = (0.6 * base + 0.4 * ink).astype(np.uint8)
    elif spec.pattern == "logo":
        for cx in (size // 4, 3 * size // 4):
            cv2.circle(img, (cx, size // 2), size // 7, ink_c, 6)
            cv2.rectangle(img, (cx - size // 10, size // 2 - 4), (cx + size // 10, size // 2 + 4), ink_c, -1)
    img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok, png = cv2.imencode(".png", img)
    assert ok
    return png.tobytes()


def _fmt(a: np.ndarray) -> str:
    return " ".join(f"{v:.6g}" for v in np.asarray(a).ravel())


GRIPPER_MASS = 0.3
"""Mass (kg) of each floating gripper (gravity-compensated; it follows its mocap target)."""
WRIST_OFFSET = 0.10
"""Distance (m) from the TCP (fingertips) to the wrist along the tool axis."""


def _gripper_xml(name: str, pos: tuple[float, float, float], rgba: str) -> str:
    """A floating parallel-jaw gripper: a mocap target and a free body welded to it.

    The gripper's frame has its origin at the TCP (between the fingertips), +z along the
    tool axis towards the wrist and +x along the jaw (closing) axis: the identity pose is
    a top-down grasp. The free body (not the mocap body) carries the fingers so that
    their contacts with the bag go through the constraint solver and can be measured.
    """
    fx, fy, fz = FINGER_HALF
    px, py, pz = PALM_HALF
    off = JAW_OPEN / 2 + fx
    return f"""
    <body name="{name}_target" mocap="true" pos="{_fmt(pos)}"/>
    <body name="{name}" pos="{_fmt(pos)}" gravcomp="1">
      <freejoint name="{name}_free"/>
      <inertial pos="0 0 0.03" mass="{GRIPPER_MASS}" diaginertia="4e-4 4e-4 2e-4"/>
      <site name="{name}_tcp" size="0.004" rgba="1 0 0 1" group="4"/>
      <geom name="{name}_finger_a" type="box" size="{fx} {fy} {fz}" pos="{-off} 0 {fz}" rgba="{rgba}"
            contype="0" conaffinity="0" friction="0.8 0.01 0.001" group="1" mass="0"
            priority="2" solref="0.004 1" solimp="0.95 0.99 0.001"/>
      <geom name="{name}_finger_b" type="box" size="{fx} {fy} {fz}" pos="{off} 0 {fz}" rgba="{rgba}"
            contype="0" conaffinity="0" friction="0.8 0.01 0.001" group="1" mass="0"
            priority="2" solref="0.004 1" solimp="0.95 0.99 0.001"/>
      <geom name="{name}_palm" type="box" size="{px} {py} {pz}" pos="0 0 {2 * fz + pz}" rgba="{rgba}"
            contype="0" conaffinity="0" group="1" mass="0"/>
      <geom name="{name}_wrist" type="cylinder" size="0.022 0.03" pos="0 0 {2 * fz + 2 * pz + 0.03}"
            rgba="0.25 0.25 0.28 1" contype="0" conaffinity="0" group="1" mass="0"/>
    </body>"""


BAG_FLEX = "bag"
"""Name of the bag's flex (its body, and its handles unless they are a flex of their own)."""
HANDLE_FLEX = "bag_handles"
"""Name of the handles' flex when :attr:`sim.physics.bag.BagSpec.handle_thickness` is set."""


@dataclass(frozen=True)
class FlexPart:
    """The part of the bag mesh one flex carries.

    Attributes:
        name: Flex name (its vertex bodies are ``{name}_{k}``).
        vertices: ``(n,)`` mesh vertex index of each of the flex's vertices, in flex order.
        elements: ``(t,)`` mesh triangle indices the flex carries.
        thickness: Shell thickness of its elasticity (m).

    """

    name: str
    vertices: np.ndarray
    elements: np.ndarray
    thickness: float


def flex_parts(mesh: BagMesh) -> list[FlexPart]:
    """How the bag mesh is split into flexes: one, or the body and the handles.

    MuJoCo's shell elasticity is one thickness per flex, so handles thinner than the body
    are a flex of their own; the rim vertices under the handles are then in both flexes
    (tied together by ``connect`` equalities in :func:`scene_xml`).

    Args:
        mesh: The bag shell.

    Returns:
        ``[body-and-handles]`` or ``[body, handles]``.

    """
    spec = mesh.spec
    every = np.arange(len(mesh.elements))
    if spec.handle_thickness is None:
        return [FlexPart(BAG_FLEX, np.arange(mesh.nvert), every, spec.thickness)]
    body, hand = every[mesh.body], every[~mesh.body]
    return [
        FlexPart(BAG_FLEX, np.unique(mesh.elements[body]), body, spec.thickness),
        FlexPart(HANDLE_FLEX, np.unique(mesh.elements[hand]), hand, spec.handle_thickness),
    ]


def stretch_bend_yield(spec: BagSpec) -> tuple[float, float]:
    """MuJoCo's (stretching, bending) yield strains of the bag's flexes.

    With a compression yield the stretching yield is that strain, made one-sided after
    every step by :class:`sim.physics.film.CompressionYield`.
    """
    stretch = spec.compression_yield if spec.compression_yield > 0 else spec.yield_strain[0]
    return (stretch, spec.yield_strain[1])


def _flex_xml(part: FlexPart, mesh: BagMesh, mass: float) -> str:
    """The ``flexcomp`` of one part: its vertices, triangles, texture coordinates and materials."""
    spec = mesh.spec
    local = np.full(mesh.nvert, -1)
    local[part.vertices] = np.arange(len(part.vertices))
    elements = local[mesh.elements[part.elements]]
    mats = " ".join(mesh.materials[int(t)] for t in part.elements)
    return f"""
    <flexcomp name="{part.name}" type="direct" dim="2" radius="{spec.radius}" mass="{mass:.6g}"
              point="{_fmt(mesh.points[part.vertices])}" element="{_fmt(elements)}"
              texcoord="{_fmt(mesh.texcoords[part.vertices])}" material="{mats}">
      <contact passive="true" selfcollide="auto" condim="3" friction="{spec.friction} 0.005 0.0001" priority="1"
               solref="0.002 1" solimp="0.99 0.999 0.001" contype="{_BAG}"
               conaffinity="{_TABLE | _BAG | _GRIPPER | _OBJECT}"/>
      <elasticity young="{spec.young}" poisson="{spec.poisson}" thickness="{part.thickness}"
                  damping="{spec.damping}" elastic2d="both" yield="{_fmt(stretch_bend_yield(spec))}"/>
    </flexcomp>"""


def scene_xml(mesh: BagMesh, *, timestep: float = TIMESTEP) -> tuple[str, dict[str, bytes]]:
    """MJCF of the work cell holding ``mesh``, and its in-memory assets.

    Args:
        mesh: The bag shell (its rest shape is placed standing at the table centre).
        timestep: Physics step (s).

    Returns:
        ``(xml, assets)`` for :meth:`mujoco.MjModel.from_xml_string`.

    """
    spec = mesh.spec
    tw, td = TABLE_SIZE
    fovy = math.degrees(2 * math.atan(VIEW_DEPTH / 2 / CAMERA_HEIGHT))
    objects = []
    for i, (x, y) in enumerate(OBJECT_POSES):
        objects.append(f"""
    <body name="object_{i}" pos="{x} {y} {OBJECT_HEIGHT / 2 + 1e-4}">
      <freejoint name="object_{i}_free"/>
      <geom name="object_{i}_body" type="cylinder" size="{OBJECT_RADIUS} {OBJECT_HEIGHT / 2 - 0.01}" pos="0 0 -0.01"
            mass="{OBJECT_MASS * 0.85}" rgba="0.20 0.55 0.85 1" contype="{_OBJECT}"
            conaffinity="{_TABLE | _BAG | _OBJECT}" friction="0.6 0.01 0.001" condim="3"/>
      <geom name="object_{i}_cap" type="cylinder" size="{OBJECT_RADIUS * 0.55} 0.01"
            pos="0 0 {OBJECT_HEIGHT / 2 - 0.01}"
            mass="{OBJECT_MASS * 0.15}" rgba="0.95 0.95 0.95 1" contype="{_OBJECT}"
            conaffinity="{_TABLE | _BAG | _OBJECT}"/>
    </body>""")
    eq = []
    for g in ("left", "right"):
        for k in range(GRASP_SLOTS):
            eq.append(
                f'<connect name="{g}_grasp_{k}" body1="{g}_gripper" body2="bag_0" anchor="0 0 0" active="false" '
                'solref="0.002 1" solimp="0.99 0.999 0.001"/>'
            )
        for i in range(len(OBJECT_POSES)):
            eq.append(
                f'<weld name="{g}_hold_{i}" body1="{g}_gripper" body2="object_{i}" active="false" '
                'solref="0.004 1" solimp="0.99 0.999 0.001"/>'
            )
    parts = flex_parts(mesh)
    nvert = sum(len(p.vertices) for p in parts)
    flex_xml = "".join(_flex_xml(p, mesh, spec.mass * len(p.vertices) / nvert) for p in parts)
    if len(parts) == 2:
        body, hand = parts
        local = {int(v): k for k, v in enumerate(body.vertices)}
        for j, v in enumerate(hand.vertices):
            if int(v) in local:  # a rim vertex both flexes have: tie the handle's copy to the body's
                eq.append(
                    f'<connect name="handle_tie_{j}" body1="{body.name}_{local[int(v)]}" body2="{hand.name}_{j}" '
                    'anchor="0 0 0" solref="0.002 1" solimp="0.99 0.999 0.001"/>'
                )
    xml = f"""
<mujoco model="autobag_{spec.name}">
  <compiler autolimits="true"/>
  <option timestep="{timestep}" integrator="discrete" solver="Newton" iterations="50" tolerance="1e-8"/>
  <visual>
    <quality offsamples="0" shadowsize="0"/>
    <global offwidth="{OFFSCREEN_SIZE[0]}" offheight="{OFFSCREEN_SIZE[1]}" fovy="{fovy:.4f}"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <texture name="bag_print" type="2d" file="bag_print.png"/>
    <texture name="table_tex" type="2d" builtin="flat" width="64" height="64" rgb1="0.36 0.30 0.24" mark="random"
             random="0.05" markrgb="0.30 0.25 0.2"/>
    <material name="{FILM_MATERIAL}" texture="bag_print" rgba="1 1 1 {spec.colour[3]}" specular="0.6" shininess="0.7"/>
    <material name="{RIM_MATERIAL}" texture="bag_print" rgba="1 1 1 {spec.colour[3]}" specular="0.6" shininess="0.7"/>
    <material name="{HANDLE_MATERIAL}" texture="bag_print" rgba="1 1 1 {spec.colour[3]}" specular="0.6"
              shininess="0.7"/>
    <material name="table" texture="table_tex" texrepeat="4 4" rgba="1 1 1 1" specular="0.1"/>
  </asset>
  <worldbody>
    <light name="key" directional="true" pos="0.3 -0.3 2" dir="-0.15 0.15 -1" castshadow="false"
           diffuse="0.55 0.55 0.55" specular="0.3 0.3 0.3"/>
    <camera name="{CAMERA_NAME}" pos="0 0 {CAMERA_HEIGHT}" xyaxes="1 0 0 0 1 0" fovy="{fovy:.6f}"/>
    <geom name="table" type="box" size="{tw / 2} {td / 2} 0.02" pos="0 0 -0.02" material="table"
          contype="{_TABLE}" conaffinity="{_BAG | _OBJECT}" friction="0.5 0.01 0.001"/>
    <geom name="floor" type="plane" size="3 3 0.1" pos="0 0 -0.75" rgba="0.15 0.15 0.17 1"
          contype="{_TABLE}" conaffinity="{_BAG | _OBJECT}"/>
    {_gripper_xml("left_gripper", (-0.6, 0.0, 0.45), "0.85 0.55 0.2 1")}
    {_gripper_xml("right_gripper", (0.6, 0.0, 0.45), "0.3 0.65 0.35 1")}
    {"".join(objects)}
    {flex_xml}
  </worldbody>
  <equality>
    {chr(10).join("    " + e for e in eq)}
  </equality>
</mujoco>
"""
    return xml, {"bag_print.png": _print_texture(spec)}


@dataclass
class Scene:
    """A compiled work cell and its indices.

    Attributes:
        mesh: The bag shell.
        model: Compiled model.
        data: Its data.
        flex: Flex id of the bag (its body).
        flexes: Flex ids of every part of the bag (see :func:`flex_parts`), body first.
        vert_body: ``(N,)`` body id of each bag vertex (of the body's flex where a rim
            vertex is in both flexes).
        vert_dof: ``(N, 3)`` dof addresses of each vertex's x, y, z slide joints.
        vert_qpos: ``(N, 3)`` qpos addresses of the same joints.
        rest: ``(N, 3)`` rest-shape vertex positions (world frame, as compiled).
        copy_of: ``(K,)`` mesh vertex each handle-flex copy of a rim vertex is tied to
            (empty with one flex); ``copy_dof``, ``copy_qpos``: ``(K, 3)`` its dofs and qpos.
        edges: ``(E, 2)`` mesh edges and ``rest_len`` their rest lengths.
        vertex_mass: ``(N,)`` mass (kg) of each bag vertex, its handle-flex copy's included
            (they move as one); they sum to the bag's mass (:attr:`BagSpec.mass_lumping`).
        mocap: ``{"left": id, "right": id}`` mocap index of each gripper.
        gripper_body: body id of each gripper.
        fingers: geom ids of each gripper's two fingers.
        grasp_eq: equality ids of each gripper's vertex-grasp pool.
        hold_eq: ``hold_eq[gripper][i]``: weld id holding object ``i``.
        object_body: body id of each object; ``object_qpos`` qpos address of its free joint.

    """

    mesh: BagMesh
    model: mujoco.MjModel
    data: mujoco.MjData
    flex: int
    flexes: tuple[int, ...]
    vert_body: np.ndarray
    vert_dof: np.ndarray
    vert_qpos: np.ndarray
    rest: np.ndarray
    copy_of: np.ndarray
    copy_dof: np.ndarray
    copy_qpos: np.ndarray
    edges: np.ndarray
    rest_len: np.ndarray
    vertex_mass: np.ndarray
    mocap: dict[str, int]
    gripper_body: dict[str, int]
    fingers: dict[str, tuple[int, int]]
    grasp_eq: dict[str, np.ndarray]
    hold_eq: dict[str, list[int]]
    object_body: list[int]
    object_qpos: list[int]
    object_geoms: list[tuple[int, ...]] = field(default_factory=list)

    @property
    def flex_names(self) -> tuple[str, ...]:
        """Names of the bag's flexes, body first (what the renderer draws as the bag)."""
        return tuple(mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_FLEX, f) for f in self.flexes)

    @property
    def positions(self) -> np.ndarray:
        """Current ``(N, 3)`` bag vertex positions (from ``qpos``, so always the current state)."""
        return self.rest + self.data.qpos[self.vert_qpos]

    @property
    def velocities(self) -> np.ndarray:
        """Current ``(N, 3)`` bag vertex velocities (a copy)."""
        return self.data.qvel[self.vert_dof]

    def set_positions(self, xyz: np.ndarray, zero_velocity: bool = True) -> None:
        """Put every bag vertex at ``xyz`` (``(N, 3)``, world frame) and recompute kinematics."""
        dq = np.asarray(xyz) - self.rest
        self.data.qpos[self.vert_qpos] = dq
        self.data.qpos[self.copy_qpos] = dq[self.copy_of]  # a tied copy sits where its vertex is
        if zero_velocity:
            self.data.qvel[self.vert_dof] = 0.0
            self.data.qvel[self.copy_dof] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def object_positions(self) -> np.ndarray:
        """``(K, 3)`` positions of the objects' centres."""
        return self.data.xpos[self.object_body].copy()

    def contact_wrench(
        self, geoms: tuple[int, ...], about: np.ndarray | None = None, *, film_only: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """Total contact force on ``geoms`` and its torque about a point (world frame).

        What a force/torque sensor carrying those geoms reads.

        Args:
            geoms: Geom ids of one body (a gripper's fingers, an object).
            about: Point (m) the torque is taken about; ``None`` leaves the torque zero.
            film_only: Count only contacts with the bag's flex.

        Returns:
            ``(force, torque)``, each ``(3,)``, N and N m.

        """
        m, d = self.model, self.data
        force = np.zeros(3)
        torque = np.zeros(3)
        if d.ncon == 0:
            return force, torque
        hit = np.isin(d.contact.geom[: d.ncon], geoms)
        use = hit.any(axis=1)
        if film_only:
            use &= (d.contact.flex[: d.ncon] >= 0).any(axis=1)
        f6 = np.zeros(6)
        for i in np.flatnonzero(use):
            mujoco.mj_contactForce(m, d, int(i), f6)
            c = d.contact[int(i)]
            fw = c.frame.reshape(3, 3).T @ f6[:3]
            if hit[i, 0]:  # the force acts on geom 2 from geom 1: flip where ours is geom 1
                fw = -fw
            force += fw
            if about is not None:
                torque += np.cross(c.pos - about, fw)
        return force, torque

    def object_film_force(self, index: int) -> float:
        """Magnitude (N) of the net force the bag's film exerts on object ``index`` now.

        What a force/torque sensor between the jaws and the object would read, less the
        object's own weight.
        """
        return float(np.linalg.norm(self.contact_wrench(self.object_geoms[index], film_only=True)[0]))


def _slides(model: mujoco.MjModel, bodies: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(K, 3)`` dof and qpos addresses of the x, y, z slide joints of flex vertex bodies."""
    xyz = np.arange(3)[None, :]
    return model.body_dofadr[bodies][:, None] + xyz, model.jnt_qposadr[model.body_jntadr[bodies]][:, None] + xyz


def build_scene(bag: str | BagSpec, *, timestep: float = TIMESTEP) -> Scene:
    """Compile the work cell for a bag.

    Args:
        bag: Bag name (see :data:`sim.physics.bag.BAGS`) or parameters.
        timestep: Physics step (s).

    Returns:
        The scene, at its reference configuration (bag standing at the table centre).

    """
    mesh = build_mesh(get_bag(bag))
    xml, assets = scene_xml(mesh, timestep=timestep)
    model = mujoco.MjModel.from_xml_string(xml, assets)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    n = mesh.nvert
    flexes, vert_body, rest = [], np.full(n, -1), np.zeros((n, 3))
    copy_body, copy_of = [], []
    part_bodies = []
    for part in flex_parts(mesh):
        f = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, part.name)
        flexes.append(f)
        vadr = model.flex_vertadr[f]
        bodies = model.flex_vertbodyid[vadr : vadr + len(part.vertices)]
        part_bodies.append((part, bodies))
        xyz = data.flexvert_xpos[vadr : vadr + len(part.vertices)]
        first = vert_body[part.vertices] < 0  # the body's flex comes first and owns shared vertices
        vert_body[part.vertices[first]] = bodies[first]
        rest[part.vertices[first]] = xyz[first]
        copy_body.extend(bodies[~first])
        copy_of.extend(part.vertices[~first])
    flex = flexes[0]
    vertex_mass = _lump_masses(model, data, mesh, part_bodies)
    vert_dof, vert_qpos = _slides(model, vert_body)
    copy_dof, copy_qpos = _slides(model, np.array(copy_body, dtype=int))
    edges = mesh.edges()
    rest_len = np.linalg.norm(rest[edges[:, 0]] - rest[edges[:, 1]], axis=1)

    def bid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    def gid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

    def eid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, name)

    grippers = ("left", "right")
    objects = list(range(len(OBJECT_POSES)))
    obj_body = [bid(f"object_{i}") for i in objects]
    return Scene(
        mesh=mesh,
        model=model,
        data=data,
        flex=flex,
        flexes=tuple(flexes),
        vert_body=vert_body,
        vert_dof=vert_dof,
        vert_qpos=vert_qpos,
        rest=rest,
        copy_of=np.array(copy_of, dtype=int),
        copy_dof=copy_dof,
        copy_qpos=copy_qpos,
        edges=edges,
        rest_len=rest_len,
        vertex_mass=vertex_mass,
        mocap={g: int(model.body_mocapid[bid(f"{g}_gripper_target")]) for g in grippers},
        gripper_body={g: bid(f"{g}_gripper") for g in grippers},
        fingers={g: (gid(f"{g}_gripper_finger_a"), gid(f"{g}_gripper_finger_b")) for g in grippers},
        grasp_eq={g: np.array([eid(f"{g}_grasp_{k}") for k in range(GRASP_SLOTS)]) for g in grippers},
        hold_eq={g: [eid(f"{g}_hold_{i}") for i in objects] for g in grippers},
        object_body=obj_body,
        object_qpos=[int(model.jnt_qposadr[model.body_jntadr[b]]) for b in obj_body],
        object_geoms=[(gid(f"object_{i}_body"), gid(f"object_{i}_cap")) for i in objects],
    )


def _lump_masses(
    model: mujoco.MjModel, data: mujoco.MjData, mesh: BagMesh, part_bodies: list[tuple[FlexPart, np.ndarray]]
) -> np.ndarray:
    """Give each flex vertex body its share of the film's mass; return each mesh vertex's mass.

    The flexcomp splits its mass evenly over its vertices. With ``mass_lumping="area"``
    each vertex body gets instead the mass of a third of each of its flex's triangles (a
    rim vertex in both flexes: the body's triangles to the body's vertex, the handles'
    to the copy), and the model's mass-derived constants are recomputed.

    Args:
        model: The compiled model.
        data: Its data.
        mesh: The bag shell.
        part_bodies: Each flex part with its vertex bodies, in the flex's vertex order.

    Returns:
        ``(N,)`` mass of each mesh vertex, its copy's included.

    """
    spec = mesh.spec
    out = np.zeros(mesh.nvert)
    total = mesh.lumped_areas().sum()
    for part, bodies in part_bodies:
        if spec.mass_lumping == "area":
            model.body_mass[bodies] = spec.mass * mesh.lumped_areas(part.elements)[part.vertices] / total
        out[part.vertices] += model.body_mass[bodies]
    if spec.mass_lumping == "area":
        mujoco.mj_setConst(model, data)
        mujoco.mj_forward(model, data)
    return out


def camera_model(width: int, height: int) -> CameraModel:
    """Pixel <-> table mapping of the overhead camera at a resolution.

    The camera looks straight down from :data:`CAMERA_HEIGHT`, image columns along +x
    and rows along -y, its vertical field of view spanning :data:`VIEW_DEPTH` at the
    table; pixel ``(u, v)`` has its centre at ``(u + 0.5, v + 0.5)``, as MuJoCo renders.

    Args:
        width: Image width (px).
        height: Image height (px).

    Returns:
        The camera model for the table plane (z = 0).

    """
    s = VIEW_DEPTH / height
    h = np.array([[s, 0.0, (0.5 - width / 2) * s], [0.0, -s, (height / 2 - 0.5) * s], [0.0, 0.0, 1.0]])
    return CameraModel(width=width, height=height, pixel_to_table_h=h)


def project(points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pinhole projection of world points into the overhead image (float pixel coordinates).

    Args:
        points: ``(N, 3)`` world points (m).
        width: Image width (px).
        height: Image height (px).

    Returns:
        ``(N, 2)`` ``(u, v)``; points above the camera are not handled.

    """
    p = np.asarray(points, dtype=float)
    f = height / 2 / (VIEW_DEPTH / 2 / CAMERA_HEIGHT)  # focal length in pixels
    depth = CAMERA_HEIGHT - p[:, 2]
    u = width / 2 + f * p[:, 0] / depth - 0.5
    v = height / 2 - f * p[:, 1] / depth - 0.5
    return np.stack([u, v], axis=1)
