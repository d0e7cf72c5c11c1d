"""Admittance controller C: force tracking along the tool z axis (paper eqs. 16–17).

Eq. 16 is a mass–damper–spring on the error ``e`` between the commanded and the planned
position along the tool axis z_E::

    m_f ë + b_f ė + k_f e = Δf,        Δf = f_d − f_e

with ``f_d`` the desired normal force of eq. 13 and ``f_e`` the measured contact force
(positive when pressing). The output ``ė`` is the correction speed ``Δv_z`` that eq. 14
adds to the planner's velocity along z_E.

How eq. 17 is discretised here, and why
---------------------------------------
Eq. 17 as printed writes the commanded z speed and acceleration as::

    ẋ_cz(k) = ẍ_cz(k) dt + ẋ_e(k)
    ẍ_cz(k) = (Δf(k) − b_f [ẋ_c(k−1) − ẋ_e(k)] − k_f [x_c(k−1) − x_e(k)]) / m_f + ẍ_e(k)

i.e. eq. 16 on ``e = x_c − x_e`` with the error rate and error of the previous command
against the current ``x_e`` and an explicit Euler step of ``ë``. Two readings of ``x_e``:

* the *measured* tool z (its velocity and acceleration by finite differences). On a
  position-servoed arm that tracks its command, ``x_c(k−1) − x_e(k)`` is only the servo
  lag, the k_f and b_f terms act on that lag, and ``ẍ_e`` (a second finite difference,
  noise × 1/dt²) turns the velocity update into an extrapolation
  ``v(k) ≈ 2 v(k−1) − v(k−2) + dt Δf / m_f``: a double integrator of the force error,
  unstable against a stiff surface. We do not use this reading.
* the *planned* motion (the planner alone, which eq. 14 adds separately as ``v_B``): then
  ``x_c − x_e`` is the accumulated correction ``e = Σ Δv_z dt``, ``ẋ_c − ẋ_e = ė``, the
  planner's ``ẋ_e, ẍ_e`` cancel from the error dynamics, and eq. 17 is eq. 16 on ``e``.
  This is the reading implemented.

The step itself: eq. 17 is explicit Euler, whose damping factor per step is
``1 − dt b_f / m_f``; with the paper's values (dt = 0.02 s, b_f = 80, m_f = 1) that is
−0.6, so the correction speed would flip sign every period. We take the implicit
(backward) Euler step of the same equation, stable for any dt and with the same steady
state (``ė = 0, k_f e = Δf``)::

    ė(k) = (m_f ė(k−1) / dt + Δf(k) − k_f e(k−1)) / (m_f / dt + b_f + k_f dt)
    e(k) = e(k−1) + dt ė(k)

``[control.admittance_c] discretisation = "explicit"`` takes eq. 17's own explicit Euler
step instead (``pipelines/paper.toml``)::

    ë(k) = (Δf(k) − b_f ė(k−1) − k_f e(k−1)) / m_f
    ė(k) = ė(k−1) + dt ë(k)
    e(k) = e(k−1) + dt ė(k)

Its homogeneous factor is ``1 − dt b_f / m_f`` (−0.6 at the paper's values): stable, as
``|−0.6| < 1``, but the correction speed rings with alternating sign, decaying by 0.6 per
period. Both steps have the same steady state.

The stiffness term leaves a steady force error of ``k_f e``; ``e`` grows while the tool
travels through free space towards the surface, so the supervisor resets the state when
contact is made (docs/architecture.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated

from posedyn_cli.control.admittance import DAMPING, MASS
from posedyn_cli.ranges import Range

#: The steps of eq. 16 that ``[control.admittance_c] discretisation`` names.
DISCRETISATIONS = ("implicit", "explicit")


@dataclass(frozen=True)
class AdmittanceCParams:
    """Mass (kg), damping (N·s/m) and stiffness (N/m) of admittance C (paper §3.2).

    Also the ``[control.admittance_c]`` table of the pipeline file.

    Attributes
    ----------
    mass, damping, stiffness : float
        ``m_f``, ``b_f``, ``k_f`` of eq. 16 (paper: 1, 80, 10).
    max_speed : float
        Cap on the correction speed ``|Δv_z|``, m/s (a safety bound, not in the paper;
        ``[reproduce] controller_speed_caps = false`` lifts it).
    discretisation : {"implicit", "explicit"}
        Step of eq. 16: backward Euler (default) or eq. 17's explicit Euler as printed.
    """

    mass: Annotated[float, MASS] = 1.0
    damping: Annotated[float, DAMPING] = 80.0
    stiffness: Annotated[
        float, Range(0, 1e5, "N/m", "k_f e: 50 N at 0.5 mm of accumulated correction")
    ] = 10.0
    max_speed: Annotated[
        float, Range(0, 1, "m/s", "the UR5e's TCP speed is at most 1 m/s", min_open=True)
    ] = 0.05
    discretisation: str = "implicit"

    def __post_init__(self) -> None:
        if not self.mass > 0:
            raise ValueError("mass must be > 0")
        if not (self.damping >= 0 and self.stiffness >= 0):
            raise ValueError("damping and stiffness must be >= 0")
        if not 0 < self.max_speed < math.inf:
            raise ValueError("max_speed must be > 0")
        if self.discretisation not in DISCRETISATIONS:
            raise ValueError("discretisation must be 'implicit' or 'explicit'")


@dataclass
class AdmittanceC:
    """Admittance C along the tool axis: force error → correction speed ``Δv_z`` (m/s).

    Attributes
    ----------
    params : AdmittanceCParams
        Gains.
    error : float
        Accumulated correction ``e`` along z_E since the last reset, m.
    rate : float
        Correction speed ``ė`` (the last output), m/s.
    capped : bool
        Whether ``params.max_speed`` caps the correction speed.
    """

    params: AdmittanceCParams = field(default_factory=AdmittanceCParams)
    error: float = 0.0
    rate: float = 0.0
    capped: bool = True

    def reset(self, rate: float = 0.0) -> None:
        """Zero the accumulated correction; keep ``rate`` as the current correction speed."""
        self.error = 0.0
        self.rate = float(rate)

    def update(self, force_error: float, dt: float) -> float:
        """One step of eq. 16, implicit or explicit Euler (see the module docstring).

        Parameters
        ----------
        force_error : float
            ``Δf = f_d − f_e`` along z_E, N (positive: press harder).
        dt : float
            Control period, s.

        Returns
        -------
        float
            The correction speed ``Δv_z`` along +z_E (into the surface), m/s.
        """
        p = self.params
        if p.discretisation == "explicit":
            accel = (float(force_error) - p.damping * self.rate - p.stiffness * self.error) / p.mass
            rate = self.rate + dt * accel
        else:
            rate = (p.mass * self.rate / dt + float(force_error) - p.stiffness * self.error) / (
                p.mass / dt + p.damping + p.stiffness * dt
            )
        if self.capped:
            rate = min(max(rate, -p.max_speed), p.max_speed)
        self.rate = rate
        self.error += dt * rate
        return rate
