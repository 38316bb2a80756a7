"""Constants of the face's mass-spring mesh and the explicit integrator's step bound (thesis §4.6).

Used by :mod:`codec.synthesis.springs`.  Units: mass 1, time in frame intervals, so stiffness is
in (1 / frame)^2; the equations are homogeneous in length, so the constants hold in pixels or
model units alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SpringParams", "explicit_step_bound"]


@dataclass(frozen=True)
class SpringParams:
    """Constants of the mesh (defaults: slightly overdamped skin, §4.6).

    Units: mass 1, time in frame intervals, so stiffness is in (1 / frame)^2; the equations
    are homogeneous in length (the strain threshold is relative), so the constants hold in
    pixels or model units alike.  With the defaults, on a 13 x 12 grid with two driven rows, a
    driven node covers ~86 % of its delta in one frame and ~93 % after ten, the rows beside it
    ~47 %, and ten frames after release every node is back within 6 % of the delta; on the
    shipped face wireframe (node degree up to 11) 24 steps per frame are within the explicit
    bound.  A stiffer drive tracks closer but needs more steps (:meth:`SpringMesh.stable_step`).

    Attributes
    ----------
    mass : float
        Mass m_i of every node (eq. 4.28).
    stiffness : float
        Small-strain stiffness alpha_k of every spring (eq. 4.33).
    stiffness_large : float
        Large-strain stiffness beta_k > alpha_k, used beyond the strain threshold (eq. 4.33).
    strain_threshold : float
        e^c_k as a fraction of the rest length l_k (eq. 4.33).
    damping_ratio : float
        zeta in gamma_i = 2 zeta sqrt(m_i k_i), k_i the stiffness node i feels with its
        neighbours held (sum of its springs' alpha_k and its attachment); zeta > 1 is the
        "slightly overdamped behaviour" of §4.6.
    anchor_stiffness : float
        Two-layer model: spring joining an undriven skin node to its virtual node (§4.6.1).
    drive_stiffness : float
        Two-layer model: spring joining a driven (eye or lip contour) skin node to its virtual
        node.
    steps_per_frame : int
        Fixed number of time steps per frame.
    integrator : {"explicit", "implicit"}
        Explicit Euler (eq. 4.29-4.32) or the implicit step (eq. 4.17-4.21) solved by
        Gauss-Seidel (eq. 4.22-4.25).
    sweeps : int
        Gauss-Seidel sweeps per implicit step.
    """

    mass: float = 1.0
    stiffness: float = 8.0
    stiffness_large: float = 24.0
    strain_threshold: float = 0.2
    damping_ratio: float = 1.1
    anchor_stiffness: float = 4.0
    drive_stiffness: float = 96.0
    steps_per_frame: int = 24
    integrator: str = "explicit"
    sweeps: int = 4

    def __post_init__(self) -> None:
        positive = {"mass": self.mass, "strain_threshold": self.strain_threshold}
        non_negative = {"stiffness": self.stiffness, "stiffness_large": self.stiffness_large,
                        "damping_ratio": self.damping_ratio, "anchor_stiffness": self.anchor_stiffness,
                        "drive_stiffness": self.drive_stiffness}
        for name, value in positive.items():
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"SpringParams.{name} must be finite and positive, got {value}")
        for name, value in non_negative.items():
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"SpringParams.{name} must be finite and non-negative, got {value}")
        if int(self.steps_per_frame) != self.steps_per_frame or self.steps_per_frame < 1:
            raise ValueError(f"SpringParams.steps_per_frame must be a whole number >= 1, got {self.steps_per_frame}")
        if int(self.sweeps) != self.sweeps or self.sweeps < 1:
            raise ValueError(f"SpringParams.sweeps must be a whole number >= 1, got {self.sweeps}")
        if self.integrator not in ("explicit", "implicit"):
            raise ValueError(f"SpringParams.integrator must be 'explicit' or 'implicit', got {self.integrator!r}")

    @property
    def dt(self) -> float:
        """Time step in frame intervals."""
        return 1.0 / self.steps_per_frame


def explicit_step_bound(mass: float, damping: float, stiffness: float) -> float:
    """Largest stable step of explicit Euler (eq. 4.31-4.32) on m x'' + gamma x' + k x = 0.

    With velocity updated first and the new velocity used for the position, the step matrix
    has determinant 1 - gamma dt / m and trace 2 - gamma dt / m - k dt^2 / m; Jury's test gives
    stability iff k dt^2 / m + 2 gamma dt / m < 4, i.e.

        dt < 4 / (g + sqrt(g^2 + 4 w^2)),   g = gamma / m,  w^2 = k / m.

    Parameters
    ----------
    mass, damping, stiffness : float
        m, gamma and k of the oscillator (for a mesh: of its stiffest mode).

    Returns
    -------
    float
        The bound on dt.
    """
    g = damping / mass
    w2 = stiffness / mass
    return 4.0 / (g + np.sqrt(g * g + 4.0 * w2))
