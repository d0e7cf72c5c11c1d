"""Admittance controller C: force tracking along the tool z axis (paper eqs. 16–17).

Eq. 16 is a mass–damper–spring on the error ``e`` between the commanded and the planned
position along the tool axis z_E::

    m_f ë + b_f ė + k_f e = Δf,        Δf = f_d − f_e

with ``f_d`` the desired normal force of eq. 13 and ``f_e`` the measured contact force
(positive when pressing). The output ``ė`` is the correction speed ``Δv_z`` that eq. 14
adds to the planner's velocity along z_E.

Three steps of eq. 16 (``[control.admittance_c] discretisation``)
-----------------------------------------------------------------
Eq. 17 as printed writes the commanded z speed and acceleration as::

    ẋ_cz(k) = ẍ_cz(k) dt + ẋ_e(k)
    ẍ_cz(k) = (Δf(k) − b_f [ẋ_c(k−1) − ẋ_e(k)] − k_f [x_c(k−1) − x_e(k)]) / m_f + ẍ_e(k)

with ``x_c, ẋ_c`` the z components in {E} of the commanded position and velocity and
``x_e, ẋ_e, ẍ_e`` the z position, velocity and acceleration of the end-effector in {E}.

``"printed"`` — eq. 17 as printed, on the *measured* tool. ``x_e`` is the measured tip
position projected on the measured tool axis z_E; ``ẋ_e`` and ``ẍ_e`` are the first and
second backward differences of the measured position (each through a first-order low-pass
of ``derivative_cutoff`` Hz, the filtering a controller reading encoder positions at the
control rate needs against the noise a second difference multiplies by 1/dt²; 0: raw
differences), projected on z_E; ``x_c(k−1)`` and ``ẋ_c(k−1)`` are the previous command's
position and commanded linear velocity, projected on the present z_E
(:class:`MeasuredMotion`). On a servo that tracks its command, ``x_c(k−1) − x_e(k)`` is
only the servo lag and ``ẍ_e`` makes the velocity update close to
``2 v(k−1) − v(k−2) + dt Δf / m_f``, a double integrator of the force error.

``"explicit-correction"`` — explicit Euler of eq. 16 on admittance C's own accumulated
correction ``e = Σ Δv_z dt`` (``x_e`` read as the *planned* motion, so that ``x_c − x_e``
is the correction and the planner's ``ẋ_e, ẍ_e`` cancel)::

    ë(k) = (Δf(k) − b_f ė(k−1) − k_f e(k−1)) / m_f
    ė(k) = ė(k−1) + dt ë(k)
    e(k) = e(k−1) + dt ė(k)

Its homogeneous factor is ``1 − dt b_f / m_f`` (−0.6 at the paper's dt = 0.02 s,
b_f = 80, m_f = 1): stable alone, but the correction speed rings with alternating sign.
This project called it "explicit" before; it is not eq. 17 as printed.

``"implicit"`` (the default) — the backward Euler step of the same equation on ``e``,
stable for any dt and with the same steady state (``ė = 0, k_f e = Δf``)::

    ė(k) = (m_f ė(k−1) / dt + Δf(k) − k_f e(k−1)) / (m_f / dt + b_f + k_f dt)
    e(k) = e(k−1) + dt ė(k)

The stiffness term leaves a steady force error of ``k_f e``; ``e`` grows while the tool
travels through free space towards the surface, so the supervisor resets the state when
contact is made (docs/architecture.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated

import numpy as np

from posedyn_cli.control.admittance import DAMPING, MASS
from posedyn_cli.ranges import Range

#: The steps of eq. 16 that ``[control.admittance_c] discretisation`` names.
DISCRETISATIONS = ("implicit", "explicit-correction", "printed")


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
    discretisation : {"implicit", "explicit-correction", "printed"}
        Step of eq. 16 (module docstring): backward Euler on the accumulated correction
        (default), explicit Euler on it, or eq. 17 as printed on the measured tool.
    derivative_cutoff : float
        Cut-off of the first-order low-pass on the measured velocity and acceleration of
        the ``"printed"`` step, Hz (0: raw backward differences; unused by the others).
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
    derivative_cutoff: Annotated[
        float, Range(0, 1e4, "Hz", "0: raw differences; below the control rate's Nyquist")
    ] = 0.0

    def __post_init__(self) -> None:
        if not self.mass > 0:
            raise ValueError("mass must be > 0")
        if not (self.damping >= 0 and self.stiffness >= 0):
            raise ValueError("damping and stiffness must be >= 0")
        if not 0 < self.max_speed < math.inf:
            raise ValueError("max_speed must be > 0")
        if self.discretisation == "explicit":
            raise ValueError(
                "discretisation 'explicit' was split: 'explicit-correction' (explicit Euler "
                "of eq. 16 on the accumulated correction, what it named) or 'printed' "
                "(eq. 17 on the measured x_e, dx_e, ddx_e)"
            )
        if self.discretisation not in DISCRETISATIONS:
            raise ValueError(f"discretisation must be one of {', '.join(DISCRETISATIONS)}")
        if not 0 <= self.derivative_cutoff < math.inf:
            raise ValueError("derivative_cutoff must be a finite number >= 0 (Hz)")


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
        if p.discretisation == "explicit-correction":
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

    def update_printed(self, force_error: float, dt: float, motion: MeasuredMotion) -> float:
        """One step of eq. 17 as printed, on the measured tool (see the module docstring).

        Parameters
        ----------
        force_error : float
            ``Δf = f_d − f_e`` along z_E, N.
        dt : float
            Control period, s.
        motion : MeasuredMotion
            The measured tool's motion and the previous command, observed this period.

        Returns
        -------
        float
            ``ẋ_cz(k)``, the correction speed ``Δv_z`` along +z_E, m/s. :attr:`error` holds
            ``x_c(k−1) − x_e(k)``.
        """
        p = self.params
        lag, lag_rate, xe_dot, xe_ddot = motion.along_tool()
        accel = (float(force_error) - p.damping * lag_rate - p.stiffness * lag) / p.mass + xe_ddot
        rate = accel * dt + xe_dot
        if self.capped:
            rate = min(max(rate, -p.max_speed), p.max_speed)
        self.rate = rate
        self.error = lag
        return rate


@dataclass
class MeasuredMotion:
    """What eq. 17 as printed reads of the measured tool, observed every control period.

    The measured tip position's first and second backward differences (each low-passed at
    ``cutoff`` Hz, 0: raw), the tool axis, and the previous command. The first period
    after construction (or :meth:`clear`) has no velocity (0), the first two no
    acceleration (0).

    Attributes
    ----------
    cutoff : float
        Low-pass cut-off, Hz (0: none).
    """

    cutoff: float = 0.0
    position: np.ndarray | None = None
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    command_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    command_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _samples: int = 0

    def clear(self) -> None:
        """Forget the history (the next observation starts the differences anew)."""
        self.position = None
        self.velocity = np.zeros(3)
        self.acceleration = np.zeros(3)
        self._samples = 0

    def observe(
        self,
        position: np.ndarray,
        tool_z: np.ndarray,
        command_position: np.ndarray,
        command_velocity: np.ndarray,
        dt: float,
    ) -> None:
        """Take this period's measured tip position (m, {B}) and tool axis z_E, and the
        previous period's commanded position (m) and linear velocity (m/s), all in {B}."""
        x = np.array(position, dtype=float)
        if self.position is not None:
            keep = 0.0 if self.cutoff <= 0 else 1.0 / (1.0 + 2.0 * math.pi * self.cutoff * dt)
            v = keep * self.velocity + (1.0 - keep) * (x - self.position) / dt
            if self._samples >= 2:
                a = (v - self.velocity) / dt
                self.acceleration = keep * self.acceleration + (1.0 - keep) * a
            self.velocity = v
        self.position = x
        self._samples += 1
        self.axis = np.array(tool_z, dtype=float)
        self.command_position = np.array(command_position, dtype=float)
        self.command_velocity = np.array(command_velocity, dtype=float)

    def along_tool(self) -> tuple[float, float, float, float]:
        """``x_c(k−1) − x_e(k)``, ``ẋ_c(k−1) − ẋ_e(k)``, ``ẋ_e(k)`` and ``ẍ_e(k)`` along the
        present z_E (m, m/s, m/s, m/s²)."""
        if self.position is None:
            raise ValueError("MeasuredMotion.along_tool before any observation")
        z = self.axis
        xe_dot = float(z @ self.velocity)
        lag = float(z @ (self.command_position - self.position))
        return lag, float(z @ self.command_velocity) - xe_dot, xe_dot, float(z @ self.acceleration)
