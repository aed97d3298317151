"""A small scene that meets every requirement of :class:`sim.render.overhead.SceneRenderer`, for its tests.

A flattened two-layer bag on the table under the ``overhead`` camera, with an occluder,
clutter and a gripper: rendering only, no physics settings.
"""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from sim.physics.bag import FILM_MATERIAL, HANDLE_MATERIAL, RIM_MATERIAL

PRINT_TEXTURE_FILE = "bag_print.png"
"""Asset name of the print texture in :func:`bag_material_xml` and :func:`bag_assets`."""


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
