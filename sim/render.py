"""Rendering of the bag scene: RGB frames, UV-light frames and ground-truth label maps.

The paper (Method, Self-Supervised Learning for Perception) paints the bag rim with red
and the handles with green UV-fluorescent paint: under regular light the paint is
invisible, under UV light everything is dark except the paint, and colour thresholding
of the UV frame gives the training labels. :class:`SceneRenderer` renders the three
frames of the same simulator state from one camera:

- :meth:`~SceneRenderer.rgb`: the scene as the model's materials describe it (a
  translucent, glossy, printed film; see :func:`bag_material_xml`).
- :meth:`~SceneRenderer.uv`: regular lights off, a faint violet spill from the UV LEDs,
  rim paint glowing red and handle paint glowing green with a strength that varies per
  frame and across the bag, plus sensor noise.
- :meth:`~SceneRenderer.labels`: exact :class:`~autobag_bt.perception.segmentation.SegClass` map,
  with occlusion from the depth buffer, like the other two.

How: the bag is a 2D flex (or two: body and handles, see :func:`sim.scene.flex_parts`)
whose elements carry one material each; MuJoCo puts one visual geom per (flex,
material) into the scene. After one ``mjv_updateScene`` the
renderer rewrites the scene's geoms and lights (never the model) for each mode: for
labels every geom is opaque black except the bag's, which get flat class colours with
emission 1 and all lights off, so the colour read back is exactly the class colour.
Segmentation rendering cannot do this: it gives one id for the whole flex.

Material naming rule (bag flex elements only): a material whose name starts with
``bag_rim`` is rim, one that starts with ``bag_handle`` is handle, any other material
(``bag_film``, ``bag_film_print``, ...) is the rest of the bag. Every bag element must
have a material.

Scene requirements, checked when a renderer is made:

- ``<visual><quality offsamples="0"/></visual>``: multisampling would blend the class
  colours at edges (inexact labels) and costs time on CPU.
- ``<visual><global offwidth=... offheight=.../></visual>`` at least the largest frame
  size used (MuJoCo's default is 640 x 480).
- The bag's flexes (``flex``, default ``bag``) must not set ``rgba`` (a flex ``rgba`` overrides
  its materials), and the camera (default ``overhead``) must exist.

Shadows are switched off per renderer (a render flag), so the XML may keep its lights'
``castshadow``; pass ``shadows=True`` for nicer, much slower video frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from autobag_bt.perception.segmentation import SegClass

FILM_MATERIAL = "bag_film"
"""Material of plain bag film (carries the print texture in :func:`bag_material_xml`)."""
RIM_MATERIAL = "bag_rim"
"""Material of the rim band (painted red in the paper)."""
HANDLE_MATERIAL = "bag_handle"
"""Material of the handles (painted green in the paper)."""
PRINT_TEXTURE_FILE = "bag_print.png"
"""Asset name of the print texture in :func:`bag_material_xml` and :func:`bag_assets`."""

LABEL_COLOURS: dict[SegClass, tuple[float, float, float]] = {
    SegClass.BACKGROUND: (0.0, 0.0, 0.0),
    SegClass.BAG: (0.0, 0.0, 1.0),
    SegClass.RIM: (1.0, 0.0, 0.0),
    SegClass.HANDLE: (0.0, 1.0, 0.0),
}
"""Flat colours of the label pass; decoded with one bit per channel."""

# Decoding table of the label pass: index = (r > 127) | (g > 127) << 1 | (b > 127) << 2.
_DECODE = np.zeros(8, dtype=np.uint8)
for _cls, _rgb in LABEL_COLOURS.items():
    _DECODE[int(_rgb[0] > 0.5) | int(_rgb[1] > 0.5) << 1 | int(_rgb[2] > 0.5) << 2] = int(_cls)

_NOISE_PAD = 32  # the UV noise is a random crop of one (H + pad, W + pad) bank drawn once

_DEFAULT_FLEX_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)


def skin_only_option() -> mujoco.MjvOption:
    """Visual options that draw the bag as its skin only (no flex edges, vertices or faces)."""
    option = mujoco.MjvOption()
    for flag, on in (
        (mujoco.mjtVisFlag.mjVIS_FLEXSKIN, True),
        (mujoco.mjtVisFlag.mjVIS_FLEXEDGE, False),
        (mujoco.mjtVisFlag.mjVIS_FLEXVERT, False),
        (mujoco.mjtVisFlag.mjVIS_FLEXFACE, False),
    ):
        option.flags[flag] = on
    return option


def material_class(name: str) -> SegClass:
    """Class of a bag element from its material name (the naming rule in the module docstring)."""
    if name.startswith(RIM_MATERIAL):
        return SegClass.RIM
    if name.startswith(HANDLE_MATERIAL):
        return SegClass.HANDLE
    return SegClass.BAG


@dataclass(frozen=True)
class UVStyle:
    """How the UV-light frame looks; the knobs that make it less than perfectly clean.

    Colours are linear RGB in [0, 1]. Strengths multiply the paint colour (as emission),
    so 1 is a fully saturated glow.

    Attributes:
        rim_colour: Glow colour of the rim paint (red in the paper).
        handle_colour: Glow colour of the handle paint (green in the paper).
        glow_range: Range of the paint's glow strength, drawn per frame and per paint.
        patchiness: Depth of a smooth multiplicative variation across the frame (uneven
            paint and UV irradiance): glow drops by up to this fraction in places.
        patch_cells: Number of cells of that variation across the frame width.
        spill: Ambient violet light of the UV LEDs, multiplied by every surface's albedo.
        film_glow: Faint bluish fluorescence of the film itself (optical brighteners).
        blur_sigma: Gaussian blur (px) of the glow: lens defocus and bloom.
        noise_sigma: Standard deviation of additive Gaussian sensor noise, in grey levels.

    """

    rim_colour: tuple[float, float, float] = (1.0, 0.12, 0.10)
    handle_colour: tuple[float, float, float] = (0.15, 1.0, 0.25)
    glow_range: tuple[float, float] = (0.6, 1.0)
    patchiness: float = 0.35
    patch_cells: int = 5
    spill: tuple[float, float, float] = (0.06, 0.03, 0.14)
    film_glow: tuple[float, float, float] = (0.01, 0.015, 0.05)
    blur_sigma: float = 0.5
    noise_sigma: float = 2.5


CLEAN_UV = UVStyle(
    glow_range=(1.0, 1.0),
    patchiness=0.0,
    spill=(0.0, 0.0, 0.0),
    film_glow=(0.0, 0.0, 0.0),
    blur_sigma=0.0,
    noise_sigma=0,
)
"""A noise-free UV frame: paint at full strength on black."""


@dataclass(frozen=True)
class Frames:
    """The three frames of one simulator state.

    Attributes:
        rgb: ``(H, W, 3)`` uint8 frame under regular light.
        uv: ``(H, W, 3)`` uint8 frame under UV light.
        labels: ``(H, W)`` uint8 ground truth, :class:`SegClass` values.

    """

    rgb: np.ndarray
    uv: np.ndarray
    labels: np.ndarray


def bag_print_texture(size: int = 256) -> np.ndarray:
    """The bag's print as an RGB image: red "THANK YOU" lines and a smiley on white.

    White texels leave the film material's colour unchanged (MuJoCo multiplies the two).
    Texture coordinates: ``u`` across the flat bag (0 left, 1 right, seen from the front)
    and ``v`` up the bag (0 at the bottom, 1 at the top of the rim), one coordinate per
    vertex. The back layer uses the same coordinates as the front (so its print is the
    mirror image): vertices shared by the layers at the side folds and the bottom seam
    can carry only one coordinate.

    Args:
        size: Side of the square texture (px).

    Returns:
        ``(size, size, 3)`` uint8 RGB image, row 0 at the top of the bag (the material
        XML loads it with ``vflip``).

    """
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    ink = (200, 35, 45)
    scale = size / 256.0
    thick = max(1, round(3 * scale))
    font = cv2.FONT_HERSHEY_DUPLEX
    for k in range(3):
        (tw, _), _ = cv2.getTextSize("THANK YOU", font, scale, thick)
        cv2.putText(
            img, "THANK YOU", ((size - tw) // 2, int(size * (0.42 + 0.16 * k))), font, scale, ink, thick, cv2.LINE_AA
        )
    cx, cy, r = size // 2, int(size * 0.2), int(size * 0.09)
    cv2.circle(img, (cx, cy), r, ink, thick, cv2.LINE_AA)
    cv2.ellipse(img, (cx, cy), (r // 2, r // 2), 0, 20, 160, ink, thick, cv2.LINE_AA)
    return img


def bag_assets(size: int = 256) -> dict[str, bytes]:
    """Asset files for :func:`bag_material_xml`, for ``MjModel.from_xml_string(xml, assets)``.

    Returns:
        ``{PRINT_TEXTURE_FILE: png_bytes}``.

    """
    ok, png = cv2.imencode(".png", cv2.cvtColor(bag_print_texture(size), cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover - OpenCV always encodes a plain uint8 image
        raise RuntimeError("could not encode the bag print texture")
    return {PRINT_TEXTURE_FILE: png.tobytes()}


def bag_material_xml(*, printed: bool = True) -> str:
    """``<asset>`` children for the bag's look: translucent, glossy LDPE film with its print.

    The three materials share one film look (the UV paint is invisible under regular
    light); only ``bag_film`` carries the print, which needs the flex's ``texcoord``.

    Args:
        printed: Include the print texture (needs :func:`bag_assets` or the PNG on disk).

    Returns:
        XML text to paste inside ``<asset>``.

    """
    film = 'rgba="0.93 0.93 0.95 0.55" specular="0.7" shininess="0.85" reflectance="0"'
    texture = f'<texture name="bag_print" type="2d" file="{PRINT_TEXTURE_FILE}" vflip="true"/>\n' if printed else ""
    film_tex = ' texture="bag_print"' if printed else ""
    return (
        f"{texture}"
        f'<material name="{FILM_MATERIAL}" {film}{film_tex}/>\n'
        f'<material name="{RIM_MATERIAL}" {film}/>\n'
        f'<material name="{HANDLE_MATERIAL}" {film}/>\n'
    )


def demo_scene_xml(
    *,
    cell: float = 0.02,
    columns: int = 15,
    rows: int = 14,
    rim_rows: int = 2,
    handle_rows: int = 5,
    back_paint: bool = True,
    occluder: bool = True,
    clutter: bool = True,
    printed: bool = True,
    frame: tuple[int, int] = (640, 480),
) -> str:
    """A small scene that meets every requirement of :class:`SceneRenderer`, for tests and benchmarks.

    A flattened two-layer bag (front and back film joined at the sides and bottom, open at
    the top) lies on a 0.90 x 0.70 m table under the ``overhead`` camera. The top
    ``rim_rows`` rows of both layers are rim, two strips of ``handle_rows`` rows above the
    body are handles, the rest is film. A box (``occluder``) hovers over part of the rim
    and film, a cylinder stands on the table and a two-finger gripper hovers near the bag.
    No physics settings: it is for rendering only.

    Args:
        cell: Grid spacing (m).
        columns: Cells across the bag.
        rows: Cells up the bag body (rim included).
        rim_rows: Rows of rim at the top of the body.
        handle_rows: Rows of each handle above the body.
        back_paint: Paint rim and handles on the (hidden) back layer too.
        occluder: Include the hovering box.
        clutter: Include the cylinder and the gripper (background that is not table).
        printed: Texture the film with :func:`bag_print_texture` (load with :func:`bag_assets`).
        frame: Largest frame (width, height) to be rendered (sets the offscreen buffer).

    Returns:
        MJCF text.

    """
    x0, y0, z_back, gap = -columns * cell / 2, -0.12, 0.004, 0.006
    handle_cols = set(range(1, 4)) | set(range(columns - 4, columns - 1))
    points: list[float] = []
    texcoord: list[float] = []
    index: dict[tuple[int, int, int], int] = {}

    def vertex(layer: int, i: int, j: int) -> int:
        # Sides and bottom are shared between the layers, as is the top seal of each handle.
        shared = j <= rows and (i in (0, columns) or j == 0)
        shared = shared or j == rows + handle_rows
        key = (0 if shared else layer, i, j)
        if key not in index:
            index[key] = len(points) // 3
            z = z_back + (gap / 2 if shared else gap * layer)
            points.extend((x0 + i * cell, y0 + j * cell, z))
            texcoord.extend((i / columns, min(1.0, j / rows)))
        return index[key]

    elements: list[int] = []
    materials: list[str] = []
    for layer in (1, 0):
        for j in range(rows + handle_rows):
            for i in range(columns):
                if j >= rows and i not in handle_cols:
                    continue
                if j >= rows:
                    name = HANDLE_MATERIAL
                elif j >= rows - rim_rows:
                    name = RIM_MATERIAL
                else:
                    name = FILM_MATERIAL
                if layer == 0 and not back_paint:
                    name = FILM_MATERIAL
                a, b = vertex(layer, i, j), vertex(layer, i + 1, j)
                c, d = vertex(layer, i, j + 1), vertex(layer, i + 1, j + 1)
                # Counter-clockwise seen from outside: from above for the front, below for the back.
                tris = ((a, b, d), (a, d, c)) if layer == 1 else ((a, d, b), (a, c, d))
                for tri in tris:
                    elements.extend(tri)
                    materials.append(name)
    box_y = y0 + (rows - rim_rows) * cell
    box = (
        f'<body name="occluder" pos="0.03 {box_y:.3f} 0.08">'
        '<geom name="occluder" type="box" size="0.05 0.035 0.02" material="bottle"/></body>'
        if occluder
        else ""
    )
    clutter_xml = """<body name="bottle_b" pos="-0.32 0.22 0.09">
      <geom type="cylinder" size="0.03 0.09" material="bottle"/>
    </body>
    <body name="gripper" pos="0.24 -0.05 0.2">
      <geom type="box" size="0.02 0.05 0.02" material="gripper"/>
      <geom type="capsule" fromto="0 -0.03 -0.02 0 -0.03 -0.1" size="0.006" material="gripper"/>
      <geom type="capsule" fromto="0 0.03 -0.02 0 0.03 -0.1" size="0.006" material="gripper"/>
    </body>"""
    fmt = " ".join
    return f"""<mujoco model="render_demo">
  <visual>
    <quality offsamples="0"/>
    <global offwidth="{frame[0]}" offheight="{frame[1]}"/>
    <headlight ambient="0.15 0.15 0.15" diffuse="0.25 0.25 0.25" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <material name="table" rgba="0.30 0.34 0.38 1" specular="0.1"/>
    <material name="bottle" rgba="0.15 0.45 0.85 1" specular="0.4"/>
    <material name="gripper" rgba="0.6 0.6 0.62 1"/>
    {bag_material_xml(printed=printed)}
  </asset>
  <worldbody>
    <light name="key" directional="true" pos="0.3 -0.4 1.5" dir="-0.2 0.27 -1" diffuse="0.6 0.6 0.6"
      specular="0.5 0.5 0.5"/>
    <camera name="overhead" pos="0 0 0.927" xyaxes="1 0 0 0 1 0" fovy="40"/>
    <geom name="table" type="box" size="0.45 0.35 0.01" pos="0 0 -0.01" material="table"/>
    {box}
    {clutter_xml if clutter else ""}
    <flexcomp name="bag" type="direct" dim="2" radius="0.001" mass="0.01"
      point="{fmt(f"{v:.5f}" for v in points)}"
      element="{fmt(map(str, elements))}"
      {'texcoord="' + fmt(f"{v:.4f}" for v in texcoord) + '"' if printed else ""}
      material="{fmt(materials)}">
      <contact selfcollide="none" conaffinity="0" contype="0"/>
      <edge equality="true"/>
    </flexcomp>
  </worldbody>
</mujoco>
"""


def load_demo_scene(**options: object) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile :func:`demo_scene_xml` (with its assets) and run ``mj_forward``.

    Args:
        **options: Keyword arguments of :func:`demo_scene_xml`.

    Returns:
        The model and its data.

    """
    model = mujoco.MjModel.from_xml_string(demo_scene_xml(**options), bag_assets())  # type: ignore[arg-type]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


class SceneRenderer:
    """RGB, UV and label frames of one camera, with one GL context reused for every frame.

    Args:
        model: The compiled scene (see the module docstring for what it must contain).
        data: Its state; every frame renders the current ``data``.
        camera: Name of the camera.
        width: Frame width (px).
        height: Frame height (px).
        flex: Name of the bag flex, or the names of its flexes (a bag whose handles are a
            flex of their own: ``("bag", "bag_handles")``).
        uv_style: Look of the UV frame.
        seed: Seed of the UV frame's randomness (glow strength, patchiness, noise).
        shadows: Render shadows in RGB frames (6-20x slower on CPU; for video only).

    Raises:
        ValueError: If the scene lacks what the renderer needs; the message says what to
            add to the XML.

    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        camera: str = "overhead",
        width: int = 160,
        height: int = 120,
        *,
        flex: str | tuple[str, ...] = "bag",
        uv_style: UVStyle | None = None,
        seed: int | None = None,
        shadows: bool = False,
    ) -> None:
        self.model = model
        self.data = data
        self.width = int(width)
        self.height = int(height)
        self.uv_style = uv_style if uv_style is not None else UVStyle()
        self.shadows = shadows
        self._rng = np.random.default_rng(seed)
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        names = (flex,) if isinstance(flex, str) else tuple(flex)
        if not names:
            raise ValueError("no bag flex named: pass flex='bag' or a tuple of the bag's flex names")
        self.flex_ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, n) for n in names)
        self.flex_id = self.flex_ids[0]
        self._check_scene(camera)
        for fid, name in zip(self.flex_ids, names, strict=True):
            self._check_flex(fid, name)
        self.material_classes = self._material_classes()
        self._slots = {fid: self._slot_classes(fid) for fid in self.flex_ids}
        self._renderer: mujoco.Renderer | None = mujoco.Renderer(model, self.height, self.width)
        self._option = skin_only_option()
        self._flags = self._renderer.scene.flags.copy()
        self._flags[mujoco.mjtRndFlag.mjRND_SHADOW] = shadows
        self._dark_flags = self._flags.copy()
        for flag in (
            mujoco.mjtRndFlag.mjRND_SHADOW,
            mujoco.mjtRndFlag.mjRND_SKYBOX,
            mujoco.mjtRndFlag.mjRND_FOG,
            mujoco.mjtRndFlag.mjRND_HAZE,
            mujoco.mjtRndFlag.mjRND_REFLECTION,
        ):
            self._dark_flags[flag] = False
        self._noise_bank: np.ndarray | None = None
        self._geom_roles: list[SegClass] = []

    # ------------------------------------------------------------------ checks

    def _check_scene(self, camera: str) -> None:
        """What the scene as a whole must have: the camera, no multisampling, a large enough buffer."""
        m = self.model
        if self.camera_id < 0:
            names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(m.ncam)]
            raise ValueError(
                f"no camera named '{camera}' in the scene (cameras: {names}); add <camera name='{camera}'>"
            )
        if m.vis.quality.offsamples != 0:
            raise ValueError(
                f"the scene renders with offsamples={m.vis.quality.offsamples}; multisampling blends the label colours "
                'at edges and is slow on CPU. Add <visual><quality offsamples="0"/></visual> to the XML.'
            )
        if self.width > m.vis.global_.offwidth or self.height > m.vis.global_.offheight:
            raise ValueError(
                f"frame {self.width}x{self.height} exceeds the offscreen buffer "
                f"{m.vis.global_.offwidth}x{m.vis.global_.offheight}; add "
                f'<visual><global offwidth="{self.width}" offheight="{self.height}"/></visual> (or larger) to the XML.'
            )

    def _check_flex(self, flex_id: int, flex: str) -> None:
        """What each of the bag's flexes must be: a dim-2 shell without rgba, every element with a material."""
        m = self.model
        if flex_id < 0:
            names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_FLEX, i) for i in range(m.nflex)]
            raise ValueError(f"no flex named '{flex}' in the scene (flexes: {names}); name the bag's flexcomp '{flex}'")
        if m.flex_dim[flex_id] != 2:
            raise ValueError(f"flex '{flex}' has dim={m.flex_dim[flex_id]}; the bag must be a dim=2 shell")
        if not np.allclose(m.flex_rgba[flex_id], _DEFAULT_FLEX_RGBA):
            raise ValueError(
                f"flex '{flex}' sets rgba={m.flex_rgba[flex_id].tolist()}, which overrides its per-element "
                "materials; remove rgba= from the flexcomp and colour the bag through its materials"
            )
        matids = self._matids(flex_id)
        if np.any(matids < 0):
            raise ValueError(
                f"{int(np.sum(matids < 0))} of {len(matids)} elements of flex '{flex}' have no material; give every "
                f"element one of {FILM_MATERIAL}, {RIM_MATERIAL}, {HANDLE_MATERIAL} "
                "(material='...' lists one name per element)"
            )

    def _matids(self, flex_id: int) -> np.ndarray:
        """Material id of each of a flex's elements, in element order."""
        m = self.model
        adr, num = m.flex_elemadr[flex_id], m.flex_elemnum[flex_id]
        return m.flex_matid[adr : adr + num].ravel()

    def _material_classes(self) -> dict[int, SegClass]:
        m = self.model
        ids = np.unique(np.concatenate([self._matids(f) for f in self.flex_ids]))
        return {int(i): material_class(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MATERIAL, int(i))) for i in ids}

    def _slot_classes(self, flex_id: int) -> list[SegClass]:
        """Class of each of a flex's scene geoms, in MuJoCo's order: materials by first use."""
        matids = self._matids(flex_id)
        _, first = np.unique(matids, return_index=True)
        return [self.material_classes[int(matids[i])] for i in sorted(first)]

    def element_classes(self) -> np.ndarray:
        """:class:`SegClass` of every bag element, flex by flex in element order (``(nelem,)`` uint8)."""
        ids = np.concatenate([self._matids(f) for f in self.flex_ids])
        return np.array([self.material_classes[int(i)] for i in ids], np.uint8)

    # --------------------------------------------------------------- rendering

    @property
    def renderer(self) -> mujoco.Renderer:
        """The underlying MuJoCo renderer."""
        if self._renderer is None:
            raise RuntimeError("SceneRenderer is closed")
        return self._renderer

    def _update(self) -> None:
        self.renderer.update_scene(self.data, camera=self.camera_id, scene_option=self._option)
        self._geom_roles = self._roles()

    def _roles(self) -> list[SegClass]:
        """Class of every geom in the current scene.

        MuJoCo makes one geom per material of the flex, ``dataid`` numbering the materials
        in order of first use; ``matid`` is set only when the flex has texture coordinates.
        """
        scene = self.renderer.scene
        roles = []
        for i in range(scene.ngeom):
            g = scene.geoms[i]
            if g.objtype != mujoco.mjtObj.mjOBJ_FLEX or g.objid not in self._slots:
                roles.append(SegClass.BACKGROUND)
            elif g.matid in self.material_classes:
                roles.append(self.material_classes[g.matid])
            elif 0 <= g.dataid < len(self._slots[g.objid]):
                roles.append(self._slots[g.objid][g.dataid])
            else:
                raise RuntimeError(f"cannot tell which material the bag's scene geom {i} (dataid {g.dataid}) has")
        return roles

    def _render(self, flags: np.ndarray) -> np.ndarray:
        r = self.renderer
        r.scene.flags[:] = flags
        return r.render()

    def _render_rgb(self) -> np.ndarray:
        return self._render(self._flags)

    def _render_uv(self) -> np.ndarray:
        style = self.uv_style
        scene = self.renderer.scene
        spill = np.asarray(style.spill, dtype=np.float32)
        for i in range(scene.nlight):
            light = scene.lights[i]
            light.ambient[:] = spill / scene.nlight
            light.diffuse[:] = 0.0
            light.specular[:] = 0.0
        if scene.nlight == 0:
            spill = np.zeros(3, dtype=np.float32)
        strength = {cls: self._rng.uniform(*style.glow_range) for cls in (SegClass.RIM, SegClass.HANDLE)}
        paint = {SegClass.RIM: style.rim_colour, SegClass.HANDLE: style.handle_colour}
        for i, cls in enumerate(self._geom_roles):
            g = scene.geoms[i]
            g.specular = 0.0
            g.reflectance = 0.0
            if cls == SegClass.BACKGROUND:
                g.emission = 0.0
                continue
            # Bag geoms are opaque in UV: occlusion as in the label pass. Shown colour is
            # emission * rgba + spill * rgba per channel.
            g.transparent = False
            g.matid = -1  # the GL context looks textures up by material id: no texture
            g.rgba[3] = 1.0
            if cls == SegClass.BAG:
                target = g.rgba[:3] * spill + np.asarray(style.film_glow, dtype=np.float32)
                g.rgba[:3] = np.minimum(1.0, target / (1.0 + spill))
                g.emission = 1.0
            else:
                g.rgba[:3] = paint[cls]
                g.emission = strength[cls]
        img = self._render(self._dark_flags)
        return self._degrade(img)

    def _degrade(self, img: np.ndarray) -> np.ndarray:
        """Uneven glow and sensor noise, with OpenCV's saturating uint8 arithmetic."""
        style = self.uv_style
        if style.patchiness > 0:
            cells_x = max(1, style.patch_cells)
            cells_y = max(1, round(cells_x * self.height / self.width))
            coarse = self._rng.uniform(1.0 - style.patchiness, 1.0, size=(cells_y + 1, cells_x + 1)).astype(np.float32)
            gain = cv2.resize(coarse, (self.width, self.height), interpolation=cv2.INTER_LINEAR)
            img = cv2.multiply(img, cv2.merge([gain, gain, gain]), dtype=cv2.CV_8U)
        if style.blur_sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), style.blur_sigma)
        if style.noise_sigma > 0:
            if self._noise_bank is None:
                shape = (self.height + _NOISE_PAD, self.width + _NOISE_PAD, 3)
                noise = self._rng.standard_normal(shape, dtype=np.float32) * style.noise_sigma
                self._noise_bank = np.round(noise).astype(np.int16)
            y, x = self._rng.integers(0, _NOISE_PAD + 1, size=2)
            img = cv2.add(img, self._noise_bank[y : y + self.height, x : x + self.width], dtype=cv2.CV_8U)
        return img

    def _render_labels(self) -> np.ndarray:
        scene = self.renderer.scene
        for i in range(scene.nlight):
            light = scene.lights[i]
            light.ambient[:] = 0.0
            light.diffuse[:] = 0.0
            light.specular[:] = 0.0
        for i, cls in enumerate(self._geom_roles):
            g = scene.geoms[i]
            g.rgba[:3] = LABEL_COLOURS[cls]
            g.rgba[3] = 1.0
            g.transparent = False
            g.emission = 0.0 if cls == SegClass.BACKGROUND else 1.0
            g.specular = 0.0
            g.reflectance = 0.0
            g.matid = -1  # the GL context looks textures up by material id: no texture
        img = self._render(self._dark_flags)
        code = (img[..., 0] >> 7) | ((img[..., 1] >> 7) << 1) | ((img[..., 2] >> 7) << 2)
        return _DECODE[code]

    def rgb(self) -> np.ndarray:
        """The frame under regular light, ``(H, W, 3)`` uint8."""
        self._update()
        return self._render_rgb()

    def uv(self) -> np.ndarray:
        """The frame under UV light, ``(H, W, 3)`` uint8: dark, rim glowing red, handles green."""
        self._update()
        return self._render_uv()

    def labels(self) -> np.ndarray:
        """Ground-truth class map, ``(H, W)`` uint8 of :class:`SegClass` values, occlusion included."""
        self._update()
        return self._render_labels()

    def render_all(self) -> Frames:
        """RGB, UV and labels of the current state from one scene update."""
        self._update()
        rgb = self._render_rgb()
        uv = self._render_uv()
        labels = self._render_labels()
        return Frames(rgb=rgb, uv=uv, labels=labels)

    def close(self) -> None:
        """Free the GL context. Safe to call twice."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
