"""An independent large-deflection model for the tests: a planar chain of N rigid uniform links joined
by torsional springs EI / l (2 EI / l at the clamp), the tip mass (and inertia) on its end, the base
moved along the lateral axis;
exact geometry (no small-angle term anywhere), integrated by scipy's DOP853.  Its springs are scaled so
that its first frequency is the beam's exactly (``stiffness_scale``), the chain's own discretisation
error set aside; its damping is stiffness-proportional, ``damping_ratio`` at mode 1."""

import numpy as np
from scipy.integrate import solve_ivp


class Chain:
    def __init__(self, beam, links=16, damping_ratio=0.0, stiffness_scale=1.0):
        n, l = links, beam.length / links
        mu, ei = beam.mass_per_length, beam.bending_stiffness
        self.n, self.l = n, l
        m_rod = mu * l
        # levers: body i (rod) has lever l for links k < i, l/2 for k = i; the tip mass lever l for all
        lev = np.zeros((n + 1, n))
        mass = np.r_[np.full(n, m_rod), beam.tip_mass]
        for i in range(n):
            lev[i, :i] = l
            lev[i, i] = l / 2
        lev[n, :] = l
        self.w = (lev * mass[:, None]).T @ lev  # W_ab
        self.b = (lev * mass[:, None]).sum(axis=0)  # B_a
        self.inertia = np.full(n, m_rod * l * l / 12)
        self.inertia[-1] += beam.tip_inertia
        kappa = stiffness_scale * ei / l
        d = np.zeros((n, n))  # relative angles phi = D theta
        for j in range(n):
            d[j, j] = 1.0
            if j:
                d[j, j - 1] = -1.0
        # the clamp's spring stands for half a link of beam on either side of the joint there is none of:
        # 2 EI / l (with EI / l the chain's first frequency is 9 % low at 8 links; with 2 EI / l, 0.4 %)
        weights = np.ones(n)
        weights[0] = 2.0
        self.k = kappa * d.T @ (weights[:, None] * d)
        m0 = self.w + np.diag(self.inertia)
        w2 = np.linalg.eigvals(np.linalg.solve(m0, self.k))
        order = np.argsort(w2.real)
        self.frequencies = np.sqrt(w2.real[order])
        # stiffness-proportional damping giving damping_ratio at mode 1
        self.c = (2 * damping_ratio / self.frequencies[0]) * self.k

    def rhs(self, t, y, u_of_t):
        n = self.n
        th, om = y[:n], y[n:]
        diff = th[:, None] - th[None, :]
        m = self.w * np.cos(diff) + np.diag(self.inertia)
        f = -(self.w * np.sin(diff)) @ (om * om) - self.k @ th - self.c @ om - u_of_t(t) * self.b * np.cos(th)
        return np.r_[om, np.linalg.solve(m, f)]

    def tip(self, y):
        n = self.n
        th, om = y[:n], y[n:]
        return self.l * np.sum(np.sin(th), axis=0), self.l * np.sum(np.cos(th) * om, axis=0)

    def run(self, t, u, t_end, state=None, max_step=2e-3, rtol=1e-10):
        """From ``state`` (None: at rest) under the base acceleration ``u`` sampled at ``t`` (linear
        between samples, 0 after), up to ``t_end``; ``rtol`` the integrator's (``atol`` 1 % of it)."""

        def u_of_t(s):
            return np.interp(s, t, u, right=0.0)

        y0 = np.zeros(2 * self.n) if state is None else state
        return solve_ivp(
            self.rhs,
            (t[0], t_end),
            y0,
            args=(u_of_t,),
            method="DOP853",
            rtol=rtol,
            atol=rtol * 1e-2,
            max_step=max_step,
            dense_output=True,
        )


def matched(beam, links=8, damping_ratio=0.0):
    """A chain whose first frequency is the beam's first."""
    plain = Chain(beam, links)
    return Chain(beam, links, damping_ratio, stiffness_scale=(beam.natural_frequency / plain.frequencies[0]) ** 2)
