"""Appearance randomisation of rendered frames: lights, camera pose, film, table (domain randomisation).

A perception model trained on four bags under one light must still see the unseen test
bag. :class:`Appearance` is one look of a render: light strength, colour and direction,
a small camera pose error, the film's tint, opacity and gloss, the print on or off and
the table's tint. :class:`~sim.render.overhead.SceneRenderer` applies it by rewriting
the scene it has just updated (``mjvScene``: its lights, cameras and geoms), never the
model, so the physics and every later default render are untouched. The RGB, UV and
label frames of one render share the look's camera pose, so labels stay pixel-true.

Only the regular-light frame is lit by the lights; the UV frame keeps its own
:class:`~sim.render.overhead.UVStyle` (regular lights off), whose randomness a look may
seed (``uv_seed``) so that a render is a function of the state and the look alone.

The camera pose error is for data only: the tree's camera model is the undisturbed one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class Appearance:
    """One look of a render; the defaults are the scene as the model describes it.

    Attributes:
        key_intensity: Factor on the scene lights' diffuse and specular light (not the headlight).
        ambient: Factor on the headlight (ambient and diffuse), the room's fill light.
        light_colour: Per-channel factor on every light's colour (white balance).
        light_dir: Direction of the scene's lights (unit vector, pointing down), or
            ``None`` for the model's.
        camera_shift: Camera position error (m), world frame.
        camera_rotation: Camera orientation error (degrees) about the camera's own axes:
            tilt about its x axis, tilt about its y axis, roll about its optical axis.
        film_tint: Per-channel factor on the film's colour and print.
        film_alpha: Film opacity (1 - transparency), or ``None`` for the material's.
        film_specular: Film specular strength (gloss), or ``None`` for the material's.
        film_shininess: Film shininess (highlight tightness, 0-1), or ``None`` for the material's.
        show_print: Whether the film shows its printed texture (off: plain tinted film).
        table_tint: Per-channel factor on the table's colour.
        uv_seed: Seed of this render's UV randomness (glow, patchiness, noise crop);
            ``None`` draws from the renderer's own stream.

    """

    key_intensity: float = 1.0
    ambient: float = 1.0
    light_colour: RGB = (1.0, 1.0, 1.0)
    light_dir: tuple[float, float, float] | None = None
    camera_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    film_tint: RGB = (1.0, 1.0, 1.0)
    film_alpha: float | None = None
    film_specular: float | None = None
    film_shininess: float | None = None
    show_print: bool = True
    table_tint: RGB = (1.0, 1.0, 1.0)
    uv_seed: int | None = None

    @property
    def moves_camera(self) -> bool:
        """Whether this look displaces the camera."""
        return any(self.camera_shift) or any(self.camera_rotation)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly fields (for a data set's manifest)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Appearance:
        """The look :meth:`to_dict` wrote."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"unknown appearance fields {unknown}; valid: {sorted(names)}")
        return cls(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items()})

    @classmethod
    def sample(cls, rng: np.random.Generator, ranges: AppearanceRanges | None = None) -> Appearance:
        """A look drawn uniformly within ``ranges`` (default :data:`DEFAULT_RANGES`)."""
        return (ranges or DEFAULT_RANGES).sample(rng)


def _uniform3(rng: np.random.Generator, lo: float, hi: float) -> RGB:
    a, b, c = rng.uniform(lo, hi, 3)
    return float(a), float(b), float(c)


@dataclass(frozen=True)
class AppearanceRanges:
    """Ranges :meth:`Appearance.sample` draws from (uniform; ``(low, high)`` pairs).

    Chosen to cover the look of a white film with a saturated print (the test bag) from
    the training bags without rendering it: per-channel tints turn the training films'
    pale blue, yellow and pink into white and one another, and their dark prints into
    reds; the print may be off (a plain film). Labels from the UV frame stay above the
    0.90 IoU target over these ranges (``benchmarks/uv_label_quality.py``).

    Attributes:
        key_intensity: Factor on the scene lights.
        ambient: Factor on the headlight.
        light_colour: Per-channel factor on light colours (drawn independently per channel).
        light_tilt_deg: Largest angle of the light direction from vertical.
        camera_shift_m: Largest camera position error per axis (m).
        camera_rotation_deg: Largest camera orientation error per axis (degrees).
        film_tint: Per-channel factor on the film colour (drawn independently per channel).
        film_alpha: Film opacity.
        film_specular: Film specular strength.
        film_shininess: Film shininess.
        print_off: Probability that the print is off.
        table_tint: Per-channel factor on the table colour (one factor times a small per-channel one).

    """

    key_intensity: tuple[float, float] = (0.6, 1.4)
    ambient: tuple[float, float] = (0.7, 1.3)
    light_colour: tuple[float, float] = (0.85, 1.1)
    light_tilt_deg: float = 35.0
    camera_shift_m: float = 0.005
    camera_rotation_deg: float = 1.5
    film_tint: tuple[float, float] = (0.75, 1.05)
    film_alpha: tuple[float, float] = (0.6, 0.9)
    film_specular: tuple[float, float] = (0.2, 0.9)
    film_shininess: tuple[float, float] = (0.3, 0.9)
    print_off: float = 0.2
    table_tint: tuple[float, float] = (0.85, 1.15)
    table_tint_channel: float = 0.05

    def sample(self, rng: np.random.Generator) -> Appearance:
        """A look drawn from these ranges with ``rng``."""
        tilt = np.radians(rng.uniform(0.0, self.light_tilt_deg))
        azimuth = rng.uniform(0.0, 2 * np.pi)
        light_dir = (
            float(np.sin(tilt) * np.cos(azimuth)),
            float(np.sin(tilt) * np.sin(azimuth)),
            float(-np.cos(tilt)),
        )
        shift = _uniform3(rng, -self.camera_shift_m, self.camera_shift_m)
        rotation = _uniform3(rng, -self.camera_rotation_deg, self.camera_rotation_deg)
        table = rng.uniform(*self.table_tint) * (1.0 + rng.uniform(-1, 1, 3) * self.table_tint_channel)
        return Appearance(
            key_intensity=float(rng.uniform(*self.key_intensity)),
            ambient=float(rng.uniform(*self.ambient)),
            light_colour=_uniform3(rng, *self.light_colour),
            light_dir=light_dir,
            camera_shift=shift,
            camera_rotation=rotation,
            film_tint=_uniform3(rng, *self.film_tint),
            film_alpha=float(rng.uniform(*self.film_alpha)),
            film_specular=float(rng.uniform(*self.film_specular)),
            film_shininess=float(rng.uniform(*self.film_shininess)),
            show_print=bool(rng.uniform() >= self.print_off),
            table_tint=(float(table[0]), float(table[1]), float(table[2])),
            uv_seed=int(rng.integers(0, 2**31 - 1)),
        )


DEFAULT_RANGES = AppearanceRanges()
"""The ranges the data collector samples from."""

DEFAULT_APPEARANCE = Appearance()
"""The scene as its model describes it; rendering with it equals rendering without a look."""


def rotation_matrix(angles_deg: tuple[float, float, float]) -> np.ndarray:
    """Rotation by small angles (degrees) about x, then y, then z (3 x 3)."""
    ax, ay, az = np.radians(angles_deg)
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


__all__ = ["DEFAULT_APPEARANCE", "DEFAULT_RANGES", "Appearance", "AppearanceRanges", "rotation_matrix"]
