"""The MuJoCo backend's configuration: every setting ``--option KEY=VALUE`` may change.

One frozen dataclass, checked when it is made: a value of the wrong type or out of its
range raises :class:`~autobag_bt.robot.options.OptionError` naming the key and the valid
range, before any scene is built. ``autobag-bt run --option help`` prints the table
:func:`autobag_bt.robot.options.describe` makes of it; ``result.json`` and
``summary.json`` record the whole configuration a trial ran with. What each film
setting means physically is in ``docs/sim.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

from autobag_bt.robot import options
from autobag_bt.robot.options import option
from sim.physics.air import FrictionParams
from sim.physics.bag import BAGS, HANDLE_PROFILES, MASS_LUMPING, BagSpec, get_bag
from sim.physics.scene import OFFSCREEN_SIZE, PERCEPTION_RESOLUTION
from sim.physics.world import SELF_COLLISION_POLICIES

FRICTION_MODELS = {"own": FrictionParams(), "shared": FrictionParams(share_weight=True)}
"""Named table-friction models (``--option friction=NAME``): ``own``, the default, caps each
touching vertex at ``mu`` times its own weight; ``shared`` adds the rest of the bag's weight
(see :class:`sim.physics.air.FrictionParams`)."""
MAX_FRAME = OFFSCREEN_SIZE
"""Largest overhead frame (px): the scene's offscreen buffer."""
MIN_FRAME = (64, 48)
"""Smallest overhead frame (px): the perception's pixel thresholds are set for frames of about 160 x 120."""


@dataclass(frozen=True)
class MujocoConfig:
    """Settings of one simulated cell (``--option KEY=VALUE``; ``--bag``, ``--tier``, ``--seed`` set three of them)."""

    bag: str = option("train1", help="bag to simulate (test is held out from training)", choices=tuple(BAGS))
    seed: int | None = option(None, help="default seed of reset (none: 0)", minimum=0)
    tier: int | None = option(None, help="initial-state tier (none: drawn from the seed)", minimum=1, maximum=3)
    resolution: tuple[int, int] = option(
        PERCEPTION_RESOLUTION,
        help="overhead frame the perception sees, WxH",
        unit="px",
        valid=f"{MIN_FRAME[0]}x{MIN_FRAME[1]} to {MAX_FRAME[0]}x{MAX_FRAME[1]}",
    )
    self_collision: str = option(
        "always", help="when the film collides with itself (docs/sim.md)", choices=SELF_COLLISION_POLICIES
    )
    realtime: bool = option(False, help="pace the simulation to the wall clock")
    friction: str = option("own", help="table friction model", choices=tuple(FRICTION_MODELS))
    video_fps: float = option(
        10.0,
        help="motion video frames per simulated second (0: none); about 4 ms of CPU a frame",
        unit="1/s",
        minimum=0.0,
        maximum=50.0,
    )
    thickness: float | None = option(
        None,
        help="film thickness of the body (none: the bag's, 5e-5)",
        unit="m",
        minimum=0.0,
        maximum=1e-3,
        exclusive_minimum=True,
    )
    handle_thickness: float | None = option(
        None,
        help="film thickness of the handles, a flex of their own (none: the body's)",
        unit="m",
        minimum=0.0,
        maximum=1e-3,
        exclusive_minimum=True,
    )
    young: float | None = option(
        None,
        help="Young's modulus of the film (none: the bag's, 2e8)",
        unit="Pa",
        minimum=0.0,
        maximum=1e11,
        exclusive_minimum=True,
    )
    bending_yield: float | None = option(
        None, help="plastic yield strain in bending, 0 elastic (none: the bag's, 1e-3)", minimum=0.0, maximum=1.0
    )
    compression_yield: float | None = option(
        None,
        help="membrane yield strain in compression only, 0 linear (none: the bag's)",
        minimum=0.0,
        maximum=0.1,
    )
    crease_recovery: float | None = option(
        None,
        help="rate a taut crease relaxes to the rest shape, 0 none (none: the bag's)",
        unit="1/s",
        minimum=0.0,
        maximum=1000.0,
    )
    mass_lumping: str | None = option(
        None, help="how the film's mass is shared by its vertices (none: area)", choices=MASS_LUMPING
    )
    handle_profile: str | None = option(
        None, help="rest shape of the handle loops (none: tent)", choices=HANDLE_PROFILES
    )

    def __post_init__(self) -> None:
        options.check(self)
        (w, h), (lo_w, lo_h), (hi_w, hi_h) = self.resolution, MIN_FRAME, MAX_FRAME
        if not (lo_w <= w <= hi_w and lo_h <= h <= hi_h):
            raise options.OptionError(
                f"option resolution: {w}x{h} is out of range; valid: {lo_w}x{lo_h} to {hi_w}x{hi_h} px"
            )

    def bag_spec(self) -> BagSpec:
        """The bag with this configuration's film settings applied."""
        spec = get_bag(self.bag)
        film = {
            "thickness": self.thickness,
            "young": self.young,
            "handle_thickness": self.handle_thickness,
            "mass_lumping": self.mass_lumping,
            "handle_profile": self.handle_profile,
            "compression_yield": self.compression_yield,
            "crease_recovery": self.crease_recovery,
        }
        changes = {k: v for k, v in film.items() if v is not None}
        if self.bending_yield is not None:
            changes["yield_strain"] = (spec.yield_strain[0], self.bending_yield)
        return spec.with_film(**changes) if changes else spec

    @property
    def friction_params(self) -> FrictionParams:
        """The named table-friction model."""
        return FRICTION_MODELS[self.friction]
