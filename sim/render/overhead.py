"""Rendering of the bag scene: RGB frames, UV-light frames and ground-truth label maps.

The paper (Method, Self-Supervised Learning for Perception) paints the bag rim with red
and the handles with green UV-fluorescent paint: under regular light the paint is
invisible, under UV light everything is dark except the paint, and colour thresholding
of the UV frame gives the training labels. :class:`SceneRenderer` renders the three
frames of the same simulator state from one camera:

- :meth:`~SceneRenderer.rgb`: the scene as the model's materials describe it (a
  translucent, glossy, printed film; see :mod:`sim.physics.scene`).
- :meth:`~SceneRenderer.uv`: regular lights off, a faint violet spill from the UV LEDs,
  rim paint glowing red and handle paint glowing green with a strength that varies per
  frame and across the bag, plus sensor noise.
- :meth:`~SceneRenderer.labels`: exact :class:`~autobag_bt.perception.segmentation.SegClass` map,
  with occlusion from the depth buffer, like the other two.

How: the bag is a 2D flex (or two: body and handles, see :func:`sim.physics.scene.flex_parts`)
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

Every frame may be rendered with an :class:`~sim.render.appearance.Appearance` (other
lights, a slightly displaced camera, another film and table look) for domain
randomisation; the same rewriting of the updated scene applies it, and the UV and label
frames of such a render see the state from the same displaced camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from autobag_bt.perception.segmentation import SegClass
from sim.physics.bag import FILM_MATERIAL, HANDLE_MATERIAL, RIM_MATERIAL
from sim.render.appearance import DEFAULT_APPEARANCE, Appearance, rotation_matrix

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
        table: Name of the table geom, tinted by an :class:`Appearance` (none such: no tint).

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
        table: str = "table",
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
        self.table_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, table)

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

    def _update(self, appearance: Appearance | None = None) -> np.random.Generator:
        """Update the scene from ``data``, apply the look; returns the rng of this render's UV randomness."""
        self.renderer.update_scene(self.data, camera=self.camera_id, scene_option=self._option)
        self._geom_roles = self._roles()
        if appearance is None or appearance == DEFAULT_APPEARANCE:
            return self._rng
        self._apply(appearance)
        return self._rng if appearance.uv_seed is None else np.random.default_rng(appearance.uv_seed)

    def _apply(self, look: Appearance) -> None:
        """Rewrite the updated scene's lights, cameras and geoms to show ``look`` (the model is untouched)."""
        scene = self.renderer.scene
        colour = np.asarray(look.light_colour, dtype=np.float32)
        for i in range(scene.nlight):
            light = scene.lights[i]
            if light.headlight:
                gain = look.ambient * colour
                light.ambient[:] = light.ambient * gain
                light.diffuse[:] = light.diffuse * gain
                light.specular[:] = light.specular * gain
                continue
            gain = look.key_intensity * colour
            light.ambient[:] = light.ambient * colour
            light.diffuse[:] = light.diffuse * gain
            light.specular[:] = light.specular * gain
            if look.light_dir is not None:
                d = np.asarray(look.light_dir, dtype=np.float64)
                light.dir[:] = d / np.linalg.norm(d)
        if look.moves_camera:
            self._move_camera(look)
        tint = np.asarray(look.film_tint, dtype=np.float32)
        table = np.asarray(look.table_tint, dtype=np.float32)
        for i, cls in enumerate(self._geom_roles):
            g = scene.geoms[i]
            if cls == SegClass.BACKGROUND:
                if self.table_geom >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM and g.objid == self.table_geom:
                    g.rgba[:3] = np.clip(g.rgba[:3] * table, 0.0, 1.0)
                continue
            g.rgba[:3] = np.clip(g.rgba[:3] * tint, 0.0, 1.0)
            if look.film_alpha is not None:
                g.rgba[3] = look.film_alpha
            if look.film_specular is not None:
                g.specular = look.film_specular
            if look.film_shininess is not None:
                g.shininess = look.film_shininess
            if not look.show_print:
                g.matid = -1  # no texture: a plain film of the (tinted) material colour

    def _move_camera(self, look: Appearance) -> None:
        """Displace both eyes of the scene camera rigidly: rotation in the camera's frame, then the shift."""
        cams = self.renderer.scene.camera
        centre = (np.asarray(cams[0].pos) + np.asarray(cams[1].pos)) / 2
        forward, up = np.asarray(cams[0].forward, float), np.asarray(cams[0].up, float)
        basis = np.column_stack([np.cross(forward, up), up, -forward])  # camera x, y, z in world
        rot = basis @ rotation_matrix(look.camera_rotation) @ basis.T
        shift = np.asarray(look.camera_shift, float)
        for cam in (cams[0], cams[1]):
            cam.pos[:] = centre + rot @ (np.asarray(cam.pos) - centre) + shift
            cam.forward[:] = rot @ np.asarray(cam.forward)
            cam.up[:] = rot @ np.asarray(cam.up)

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

    def _render_uv(self, rng: np.random.Generator) -> np.ndarray:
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
        strength = {cls: rng.uniform(*style.glow_range) for cls in (SegClass.RIM, SegClass.HANDLE)}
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
        return self._degrade(img, rng)

    def _degrade(self, img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Uneven glow and sensor noise, with OpenCV's saturating uint8 arithmetic."""
        style = self.uv_style
        if style.patchiness > 0:
            cells_x = max(1, style.patch_cells)
            cells_y = max(1, round(cells_x * self.height / self.width))
            coarse = rng.uniform(1.0 - style.patchiness, 1.0, size=(cells_y + 1, cells_x + 1)).astype(np.float32)
            gain = cv2.resize(coarse, (self.width, self.height), interpolation=cv2.INTER_LINEAR)
            img = cv2.multiply(img, cv2.merge([gain, gain, gain]), dtype=cv2.CV_8U)
        if style.blur_sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), style.blur_sigma)
        if style.noise_sigma > 0 and rng is not self._rng:  # a look's own seed: noise of its own
            noise = np.round(rng.standard_normal(img.shape, dtype=np.float32) * style.noise_sigma).astype(np.int16)
            img = cv2.add(img, noise, dtype=cv2.CV_8U)
        elif style.noise_sigma > 0:
            if self._noise_bank is None:
                shape = (self.height + _NOISE_PAD, self.width + _NOISE_PAD, 3)
                noise = self._rng.standard_normal(shape, dtype=np.float32) * style.noise_sigma
                self._noise_bank = np.round(noise).astype(np.int16)
            y, x = rng.integers(0, _NOISE_PAD + 1, size=2)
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

    def rgb(self, appearance: Appearance | None = None) -> np.ndarray:
        """The frame under regular light, ``(H, W, 3)`` uint8, with ``appearance``'s look if given."""
        self._update(appearance)
        return self._render_rgb()

    def uv(self, appearance: Appearance | None = None) -> np.ndarray:
        """The frame under UV light, ``(H, W, 3)`` uint8: dark, rim glowing red, handles green."""
        rng = self._update(appearance)
        return self._render_uv(rng)

    def labels(self, appearance: Appearance | None = None) -> np.ndarray:
        """Ground-truth class map, ``(H, W)`` uint8 of :class:`SegClass` values, occlusion included."""
        self._update(appearance)
        return self._render_labels()

    def render_all(self, appearance: Appearance | None = None) -> Frames:
        """RGB, UV and labels of the current state from one scene update, all with ``appearance``'s look.

        Args:
            appearance: The look (lights, camera pose, film, table); ``None`` or
                :data:`~sim.render.appearance.DEFAULT_APPEARANCE`: the model's.

        Returns:
            The three frames; the labels follow the look's camera pose.

        """
        rng = self._update(appearance)
        rgb = self._render_rgb()
        uv = self._render_uv(rng)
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
