"""A post-buckling film: stiff in tension, yielding early in compression, with plastic memory.

A 20-50 um plastic film buckles into wrinkles millimetres long under almost no in-plane
compression, and carries tension at its full modulus once pulled taut. A shell whose
triangles are 3-4 cm wide cannot show those wrinkles: with MuJoCo's linear membrane it
resists compression exactly as much as tension, so the coarse bag stands but cannot be
crumpled (``docs/sim.md``, "Film model"). Coarse cloth solvers meet this with a
post-buckling response (Choi and Ko 2002, "Stable but responsive cloth"; Blender keeps
separate tension and compression stiffness); here it is made from MuJoCo's own flex
plasticity, so that every force stays inside the implicit solve:

* the membrane gets a small stretching yield strain (:attr:`BagSpec.compression_yield`),
  so an element compressed past it flows: its plastic rest lengths shrink, as a film
  gathers into wrinkles the mesh cannot resolve, and it resists compression with no more
  than the yield stress (about 1 N/m at the default 1e-4: ten times what the bag's own
  weight puts on a standing wall, a tenth of what a gripper's press does);
* after every physics step :meth:`CompressionYield.apply` keeps each triangle edge's
  plastic rest length at most its manufactured length (the film never grows: MuJoCo's
  yield is symmetric and would otherwise let it flow in tension too), and lets an edge
  pulled longer than its plastic rest length have that rest length follow it at once, up
  to the manufactured length (wrinkled film pulled taut goes slack-free back to its
  manufactured size, and is then stiff);
* the bending yield (:attr:`BagSpec.yield_strain`'s second value) keeps the creases a
  crumple makes; with :attr:`BagSpec.crease_recovery` a crease whose edge is pulled taut
  relaxes back toward the rest shape's curvature at that rate (film unfolds when hung).

MuJoCo stores a 2D flex's stretching plastic state as offsets of each triangle's three
edges' squared rest lengths (``mjData.plastic`` at ``flex_plasticadr``, ``3 * elemnum``
entries in the order of ``flex_elemedge``), then one bending entry per edge
(``XMLreference``, flex ``yield``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

_STRETCH_PLASTIC = 2
"""Bit of ``flex_plasticmode`` for stretching plasticity."""
_BEND_PLASTIC = 1
"""Bit of ``flex_plasticmode`` for bending plasticity."""


@dataclass(frozen=True)
class _FlexSlots:
    """Where one flex's plastic state lies and which edges it refers to."""

    stretch: slice
    """``mjData.plastic`` entries of the stretching offsets (``3 * elemnum``)."""
    edge: np.ndarray
    """Global flex-edge id of each stretching entry."""
    rest_sq: np.ndarray
    """Manufactured squared length of each stretching entry's edge (m^2)."""
    bend: slice | None
    """``mjData.plastic`` entries of the bending state (one per edge), if bending is plastic."""
    bend_edge: np.ndarray
    """Global flex-edge id of each bending entry."""


class CompressionYield:
    """The per-step update that makes a flex's symmetric plastic yield act in compression only.

    Args:
        model: The compiled model.
        flexes: Ids of the flexes to treat (those without stretching plasticity are skipped).
        crease_recovery: Rate (1/s) at which a crease whose edge is taut relaxes toward
            the rest curvature; 0 keeps creases until bent back.
    """

    def __init__(self, model: mujoco.MjModel, flexes: tuple[int, ...], crease_recovery: float = 0.0) -> None:
        if not (crease_recovery >= 0 and np.isfinite(crease_recovery)):
            raise ValueError(f"crease_recovery must be a finite rate >= 0 1/s, got {crease_recovery}")
        self.crease_recovery = float(crease_recovery)
        self._slots: list[_FlexSlots] = []
        for f in flexes:
            mode = int(model.flex_plasticmode[f])
            if not mode & _STRETCH_PLASTIC or model.flex_dim[f] != 2:
                continue
            adr, ne = int(model.flex_plasticadr[f]), int(model.flex_elemnum[f])
            ea = int(model.flex_elemedgeadr[f])
            edge = model.flex_elemedge[ea : ea + 3 * ne] + int(model.flex_edgeadr[f])
            bend = None
            nedge = int(model.flex_edgenum[f])
            if mode & _BEND_PLASTIC:
                bend = slice(adr + 3 * ne, adr + 3 * ne + nedge)
            self._slots.append(
                _FlexSlots(
                    stretch=slice(adr, adr + 3 * ne),
                    edge=np.asarray(edge, dtype=int),
                    rest_sq=np.asarray(model.flexedge_length0[edge], dtype=float) ** 2,
                    bend=bend,
                    bend_edge=np.arange(nedge) + int(model.flex_edgeadr[f]),
                )
            )

    @property
    def active(self) -> bool:
        """Whether any flex has stretching plasticity to treat."""
        return bool(self._slots)

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Clamp the plastic state after a step: rest lengths never above manufactured, taut edges slack-free.

        The edge lengths are those MuJoCo computed at the start of the step (``flexedge_length``).
        """
        for s in self._slots:
            p = data.plastic[s.stretch]
            stretch = data.flexedge_length[s.edge] ** 2 - s.rest_sq
            # Longer than its plastic rest length: the rest length follows (the wrinkles pull
            # out); never longer than manufactured.
            data.plastic[s.stretch] = np.minimum(0.0, np.maximum(p, stretch))
            if s.bend is not None and self.crease_recovery > 0:
                taut = data.flexedge_length[s.bend_edge] ** 2 >= model.flexedge_length0[s.bend_edge] ** 2
                k = min(1.0, self.crease_recovery * model.opt.timestep)
                b = data.plastic[s.bend]
                data.plastic[s.bend] = np.where(taut, b * (1.0 - k), b)
