"""Admittance controllers A (6-D, eqs. 1–3) and B (1-D along the tool axis, eq. 6).

Both integrate ``M ξ̈ + B ξ̇ = F`` with the explicit scheme of eq. 3::

    ξ̇(k) = ξ̇(k−1) + dt · (F(k) − B ξ̇(k−1)) / M

and return the commanded velocity ξ̇(k); the caller adds ``dt · ξ̇(k)`` to the *measured*
pose (eq. 3, first line). The wrench must already be in the frame the velocity is wanted
in (eq. 2 moves the flange-sensor reading to {B}: see
:func:`posedyn_cli.geometry.wrench.transform_wrench`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

import numpy as np

from posedyn_cli.ranges import Range

#: Virtual mass of an admittance: a hand or a force moves anything from 1 g to 1 t.
MASS = Range(1e-3, 1e3, "kg", "a virtual mass a hand or a force moves, 1 g to 1 t")
#: Virtual damping: at most 1e5 N·s/m (a 50 N force then moves the tool at 0.5 mm/s).
DAMPING = Range(0, 1e5, "N·s/m", "50 N then moves the tool at 0.5 mm/s")
#: The same on the six axes (kg·m² and N·m·s/rad on the angular ones).
MASS6 = Range(1e-3, 1e3, "kg", "a virtual mass a hand moves, 1 g to 1 t (kg·m² on rx..rz)")
DAMPING6 = Range(0, 1e5, "N·s/m", "50 N then moves the tool at 0.5 mm/s (N·m·s/rad on rx..rz)")
Six = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class AdmittanceParams:
    """Diagonal mass and damping of a 6-D admittance (paper §3.1 defaults).

    Attributes
    ----------
    mass : tuple of 6 floats
        kg for the linear axes, kg·m² for the angular ones.
    damping : tuple of 6 floats
        N·s/m and N·m·s/rad.
    """

    mass: Annotated[Six, MASS6] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    damping: Annotated[Six, DAMPING6] = (0.3, 0.3, 0.3, 0.03, 0.03, 0.03)

    def __post_init__(self) -> None:
        if len(self.mass) != 6 or len(self.damping) != 6:
            raise ValueError("mass and damping need 6 values each")
        if not (min(self.mass) > 0 and min(self.damping) >= 0):
            raise ValueError("mass must be > 0 and damping ≥ 0")


@dataclass
class Admittance6D:
    """Admittance controller A: wrench in {B} → commanded twist ``[v, ω]`` in {B}."""

    params: AdmittanceParams = field(default_factory=AdmittanceParams)
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def reset(self, velocity: np.ndarray | None = None) -> None:
        """Set the remembered commanded twist (zero by default)."""
        self.velocity = np.zeros(6) if velocity is None else np.asarray(velocity, float).copy()

    def update(self, wrench: np.ndarray, dt: float) -> np.ndarray:
        """One step of eq. 3; returns the new commanded twist (a copy)."""
        # plain floats, element by element (the same rounding as the array expression
        # ``v + dt * (F - B v) / M``, without six small-array operations a period)
        v = np.asarray(self.velocity, float).tolist()
        f = np.asarray(wrench, float).tolist()
        m, b = self.params.mass, self.params.damping
        self.velocity = np.array(
            [vi + dt * (fi - bi * vi) / mi for vi, fi, bi, mi in zip(v, f, b, m, strict=True)]
        )
        return self.velocity.copy()


@dataclass(frozen=True)
class Admittance1DParams:
    """Mass (kg) and damping (N·s/m) of the 1-D admittance B (paper: m = 1, b = 0.3)."""

    mass: Annotated[float, MASS] = 1.0
    damping: Annotated[float, DAMPING] = 0.3

    def __post_init__(self) -> None:
        if not (self.mass > 0 and self.damping >= 0):
            raise ValueError("mass must be > 0 and damping ≥ 0")


@dataclass
class Admittance1D:
    """Admittance controller B: force along the tool z axis → commanded speed along it."""

    params: Admittance1DParams = field(default_factory=Admittance1DParams)
    velocity: float = 0.0

    def reset(self, velocity: float = 0.0) -> None:
        """Set the remembered commanded speed."""
        self.velocity = float(velocity)

    def update(self, force: float, dt: float) -> float:
        """One step of eq. 6 discretised like eq. 3; returns the commanded speed, m/s."""
        p = self.params
        self.velocity += dt * (float(force) - p.damping * self.velocity) / p.mass
        return self.velocity
