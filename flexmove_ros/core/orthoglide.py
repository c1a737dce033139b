"""Kinematics of the Orthoglide, a 3-axis translational parallel robot.

Three orthogonal prismatic actuators; actuator ``i`` moves its joint to ``rho_i e_i`` and is joined to
the platform point ``p`` by a parallelogram leg of length ``L``, so ``|p - rho_i e_i| = L`` and the
platform keeps a fixed orientation.  In the machine's working mode

    rho_i = p_i + sqrt(L^2 - sum_{j != i} p_j^2)

and at the isotropic point ``p = 0`` (``rho_i = L``) the Jacobian ``J = d rho / d p`` is the identity.
Positions in m, velocities in m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .units import fmt_point

# the other two axes of each actuator: rows of a 3x2 index table
_OTHERS = np.array([[1, 2], [0, 2], [0, 1]])


@dataclass(frozen=True)
class Violation:
    """Why a point (or the sample ``index`` of a path) is not allowed."""

    kind: str  # "workspace", "stroke", "singularity", "invalid"
    index: int
    message: str

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True)
class Orthoglide:
    """Geometry and admissible region of one Orthoglide.

    ``workspace_min/max``: Cartesian box of the platform (m); ``stroke_min/max``: actuator travel (m);
    ``transmission_min/max``: bounds on the velocity transmission factors, the singular values of
    ``J^-1`` (the Orthoglide's design criterion keeps them in [0.5, 2]).  A machine's values come
    from ``config/orthoglide.yaml`` (see ``flexmove_ros.io.config.robot_from_params``).
    """

    leg_length: float
    workspace_min: tuple
    workspace_max: tuple
    stroke_min: tuple
    stroke_max: tuple
    transmission_min: float = 0.5
    transmission_max: float = 2.0
    _lo: np.ndarray = field(init=False, repr=False, compare=False)
    _hi: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.leg_length) and self.leg_length > 0):
            raise ValueError(f"leg_length must be > 0 m, got {self.leg_length!r}")
        for name in ("workspace_min", "workspace_max", "stroke_min", "stroke_max"):
            value = tuple(float(x) for x in getattr(self, name))
            if len(value) != 3 or not all(math.isfinite(x) for x in value):
                raise ValueError(f"{name} must be three finite numbers (m), got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        if any(a >= b for a, b in zip(self.workspace_min, self.workspace_max)):
            raise ValueError("workspace_min must be below workspace_max on every axis")
        if any(a >= b for a, b in zip(self.stroke_min, self.stroke_max)):
            raise ValueError("stroke_min must be below stroke_max on every actuator")
        if not (0.0 < self.transmission_min < 1.0 < self.transmission_max):
            raise ValueError("transmission bounds must satisfy 0 < min < 1 < max")
        object.__setattr__(self, "_lo", np.array(self.workspace_min))
        object.__setattr__(self, "_hi", np.array(self.workspace_max))

    # ------------------------------------------------------------------ geometry
    def _leg_heights(self, p: np.ndarray) -> np.ndarray:
        """sqrt(L^2 - sum of the other two coordinates squared), per actuator; NaN where imaginary."""
        q = np.sum(p[..., _OTHERS] ** 2, axis=-1)
        rad = self.leg_length**2 - q
        with np.errstate(invalid="ignore"):
            return np.where(rad > 0.0, np.sqrt(np.maximum(rad, 0.0)), np.nan)

    def inverse(self, p):
        """Actuator positions rho (N x 3) for platform points p (N x 3, or one point of 3)."""
        p = np.asarray(p, dtype=float)
        return p + self._leg_heights(p)

    def forward(self, rho):
        """Platform points p for actuator positions rho (closed form, working mode of p = 0).

        Subtracting the leg equations pairwise gives ``rho_i p_i - rho_i^2 / 2 = c`` for all i, so
        ``p_i = c / rho_i + rho_i / 2``, and the first leg equation is a quadratic in ``c``:
        ``(sum 1/rho_i^2) c^2 + c + sum rho_i^2 / 4 - L^2 = 0``.  Its smaller root is the assembly
        mode in which ``rho_i - p_i > 0`` (the isotropic point's); the other root puts the platform
        on the far side of the actuators.  NaN where no assembly exists.
        """
        rho = np.asarray(rho, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = np.sum(1.0 / rho**2, axis=-1)
            c0 = np.sum(rho**2, axis=-1) / 4.0 - self.leg_length**2
            disc = 1.0 - 4.0 * a * c0
            root = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
            c = (-1.0 - root) / (2.0 * a)  # the smaller root: both terms negative, no cancellation
            p = c[..., None] / rho + rho / 2.0
        return p

    def jacobian(self, p):
        """J = d rho / d p (3 x 3, or N x 3 x 3): J_ii = 1, J_ij = -p_j / h_i for j != i."""
        p = np.asarray(p, dtype=float)
        h = self._leg_heights(p)
        jac = np.broadcast_to(np.eye(3), p.shape[:-1] + (3, 3)).copy()
        for i in range(3):
            for j in _OTHERS[i]:
                jac[..., i, j] = -p[..., j] / h[..., i]
        return jac

    def path_derivatives(self, p, direction):
        """rho, d rho / ds and d^2 rho / ds^2 along the straight line p + s * direction (one direction,
        or one per point).

        With them the actuator velocity and acceleration of a move ``s(t)`` on the line are exactly
        ``rho' s_dot`` and ``rho'' s_dot^2 + rho' s_ddot``.
        """
        p = np.asarray(p, dtype=float)
        d = np.asarray(direction, dtype=float)
        h = self._leg_heights(p)
        pd = np.sum(p[..., _OTHERS] * d[..., _OTHERS], axis=-1)
        dd = np.sum(d[..., _OTHERS] ** 2, axis=-1)
        rho = p + h
        d1 = d - pd / h
        d2 = -dd / h - pd**2 / h**3
        return rho, d1, d2

    def transmission_factors(self, p):
        """Singular values of J^-1 (ascending), i.e. 1 / singular values of J.

        From the eigenvalues of the symmetric J^T J, which batch faster than an SVD; the bounds
        checked (0.5..2 by default) are far from the loss of precision near a singular J.
        """
        jac = self.jacobian(p)
        eig = np.linalg.eigvalsh(np.einsum("...ji,...jk->...ik", jac, jac))
        with np.errstate(divide="ignore"):
            return np.sort(1.0 / np.sqrt(np.maximum(eig, 0.0)), axis=-1)

    # ------------------------------------------------------------------ checks
    def check(self, points) -> Violation | None:
        """First reason why the point or sampled path ``points`` (N x 3) is not allowed, else None."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if pts.ndim != 2 or pts.shape[1] != 3:
            return Violation("invalid", 0, f"points must be N x 3, got shape {pts.shape}")
        bad = ~np.all(np.isfinite(pts), axis=1)
        if np.any(bad):
            i = int(np.argmax(bad))
            return Violation("invalid", i, f"point {i} is not finite: {pts[i].tolist()}")
        outside = np.any((pts < self._lo - 1e-12) | (pts > self._hi + 1e-12), axis=1)
        if np.any(outside):
            i = int(np.argmax(outside))
            return Violation(
                "workspace",
                i,
                f"point {fmt_point(pts[i])} m is outside the workspace box "
                f"{fmt_point(self.workspace_min)}..{fmt_point(self.workspace_max)} m",
            )
        rho = self.inverse(pts)
        unreachable = ~np.all(np.isfinite(rho), axis=1)
        if np.any(unreachable):
            i = int(np.argmax(unreachable))
            return Violation("singularity", i, f"point {fmt_point(pts[i])} m is out of reach of the legs")
        lo, hi = np.array(self.stroke_min), np.array(self.stroke_max)
        stroke = np.any((rho < lo - 1e-12) | (rho > hi + 1e-12), axis=1)
        if np.any(stroke):
            i = int(np.argmax(stroke))
            return Violation(
                "stroke",
                i,
                f"point {fmt_point(pts[i])} m needs actuator positions {fmt_point(rho[i])} m, outside the "
                f"strokes {fmt_point(self.stroke_min)}..{fmt_point(self.stroke_max)} m",
            )
        tf = self.transmission_factors(pts)
        poor = (tf[:, 0] < self.transmission_min) | (tf[:, -1] > self.transmission_max)
        if np.any(poor):
            i = int(np.argmax(poor))
            return Violation(
                "singularity",
                i,
                f"point {fmt_point(pts[i])} m is too close to a singularity: velocity transmission factors "
                f"{tf[i, 0]:.3f}..{tf[i, -1]:.3f} outside "
                f"[{self.transmission_min:g}, {self.transmission_max:g}]",
            )
        return None
