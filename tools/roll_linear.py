"""Linear theory of a rectangular tank rolled about a fixed axis, and the coupled roll RAO of a
ship carrying it (docs/COUPLING.md, "The linear coupled solution", derives every line).

Coordinates from the roll axis O, tank axes: x across the tank (walls at x = -L/2, L/2, O on
the centreline), y up, floor at y = y_b, mean free surface at y = y_b + h. The tank rolls by
theta about O (counter-clockwise positive). Potential flow, linear in theta:

- the Stokes-Joukowski potential Omega (Laplace, d Omega/dn = (r x n)_z on every boundary,
  the mean free surface included) carries the rigid rotation;
- the natural modes c_n(x) = cos(k_n (x + L/2)), k_n = n pi / L, carry the surface: each
  elevation amplitude beta_n obeys
      beta_n'' + 2 xi_n s_n beta_n' + s_n^2 beta_n = -(2 k_n t_n / L) (theta'' Om_n + g theta X_n)
  with s_n^2 = g k_n t_n, t_n = tanh(k_n h), X_n = int x c_n dx, Om_n = int Omega(x, y_s) c_n dx;
- the fluid's moment on the tank about O (angular momentum of the fluid about the fixed O,
  gravity on its shifted centre of mass):
      M = -I_Om theta'' - rho b sum Om_n beta_n'' - rho g b sum X_n beta_n + m g y_G theta.

At frequency w (theta = Theta e^{iwt}) M = K(w) Theta with
    K(w) = w^2 I_Om + m g y_G + rho b sum (2 k_n t_n / L) (g X_n - w^2 Om_n)^2 / (s_n^2 - w^2 + 2 i xi_n s_n w)
and the ship (I44 + A44) phi'' + B44 phi' + C44 phi = M0 e^{iwt} + M has the RAO
    phi / M0 = 1 / (C44 - w^2 (I44 + A44) + i w B44 - K(w)).
"""
from dataclasses import dataclass

import numpy as np


@dataclass
class Tank:
    """A rectangular tank's fill: length L, depth h, floor height y_b above the roll axis
    (the axis on the tank's centreline), density, breadth, gravity."""
    length: float
    depth: float
    floor_y: float = 0.0
    rho: float = 1000.0
    breadth: float = 1.0
    g: float = 9.81
    modes: int = 61          # odd surface modes 1, 3, ..., kept in the sums
    omega_terms: int = 400   # odd terms of the Stokes-Joukowski series

    @property
    def mass(self) -> float:
        return self.rho * self.breadth * self.length * self.depth

    @property
    def cg_y(self) -> float:
        return self.floor_y + self.depth / 2

    @property
    def rigid_inertia(self) -> float:
        """Inertia of the frozen fluid about O (the tank FMU's fluid.inertia)."""
        L, h = self.length, self.depth
        return self.mass * ((L**2 + h**2) / 12 + self.cg_y**2)

    def mode_numbers(self) -> np.ndarray:
        """The odd modes: the even ones are symmetric and do not couple to roll."""
        return np.arange(1, 2 * self.modes, 2)

    def wavenumbers(self) -> np.ndarray:
        return self.mode_numbers() * np.pi / self.length

    def natural_frequencies(self) -> np.ndarray:
        """s_n = sqrt(g k_n tanh(k_n h)) [rad/s], odd modes."""
        k = self.wavenumbers()
        return np.sqrt(self.g * k * np.tanh(k * self.depth))

    # --- the Stokes-Joukowski potential -------------------------------------------------
    # Omega = x y + A0 x + sum_{m odd} A_m sinh(q_m x) cos(q_m (y - y_b)), q_m = m pi / h:
    # the x y part meets the floor and surface conditions, the rest the side walls
    # (d Omega/dx = -y there), from the cosine series of h - 2 (y - y_b).
    def _omega_series(self):
        m = np.arange(1, 2 * self.omega_terms, 2)
        q = m * np.pi / self.depth
        # A_m q_m cosh(q_m L/2) = 8 h / (m pi)^2; kept as A_m cosh(q_m L/2) to avoid overflow.
        a_cosh = 8 * self.depth / (m * np.pi) ** 2 / q
        return q, a_cosh

    def omega(self, x, y):
        """Omega at points (x, y) from O (arrays of the same shape)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        q, a_cosh = self._omega_series()
        half = self.length / 2
        eta = y - self.floor_y
        # sinh(q x) / cosh(q L/2), overflow-free for |x| <= L/2.
        ratio = (np.exp(q * (np.abs(x)[..., None] - half))
                 - np.exp(-q * (np.abs(x)[..., None] + half))) / (1 + np.exp(-2 * q * half))
        ratio *= np.sign(x)[..., None]
        series = np.sum(a_cosh * ratio * np.cos(q * eta[..., None]), axis=-1)
        return x * y - (2 * self.floor_y + self.depth) * x + series

    def surface_projections(self):
        """(X_n, Om_n) for the odd modes: X_n = int x c_n dx = -2/k_n^2,
        Om_n = int Omega(x, y_s) c_n dx = -y_b X_n + sum_m 16 h / ((m pi)^2 (q_m^2 + k_n^2))."""
        k = self.wavenumbers()
        x_n = -2 / k**2
        q, _ = self._omega_series()
        m = q * self.depth / np.pi
        om_n = -self.floor_y * x_n + np.sum(
            16 * self.depth / ((m * np.pi) ** 2)[None, :] / (q[None, :] ** 2 + k[:, None] ** 2),
            axis=1)
        return x_n, om_n

    def stokes_joukowski_inertia(self, nodes: int = 400) -> float:
        """I_Om = rho b * (boundary integral of Omega dOmega/dn) [kg m^2]: the inertia of the
        fluid set rotating with the tank, the free surface held flat."""
        L, h, yb = self.length, self.depth, self.floor_y
        s, w = np.polynomial.legendre.leggauss(nodes)
        total = 0.0
        # floor (n = -y) and surface (n = +y): dOmega/dn = -x and +x
        xs = s * L / 2
        wx = w * L / 2
        total += np.sum(wx * self.omega(xs, np.full_like(xs, yb)) * (-xs))
        total += np.sum(wx * self.omega(xs, np.full_like(xs, yb + h)) * xs)
        # side walls x = +-L/2 (n = +-x): dOmega/dn = -+y ... (r x n)_z = x n_y - y n_x
        ys = yb + (s + 1) * h / 2
        wy = w * h / 2
        for side in (-1.0, 1.0):
            total += np.sum(wy * self.omega(np.full_like(ys, side * L / 2), ys) * (-ys * side))
        return self.rho * self.breadth * total

    # --- the moment ---------------------------------------------------------------------
    def mode_amplitudes(self, w, damping_ratio=0.0):
        """beta_n / Theta, complex, odd modes (last axis): the surface elevation per radian of
        harmonic roll at w; the elevation at the wall x = L/2 is -sum beta_n."""
        w = np.asarray(w, float)[..., None]
        k = self.wavenumbers()
        s = self.natural_frequencies()
        x_n, om_n = self.surface_projections()
        xi = np.broadcast_to(np.asarray(damping_ratio, float), s.shape)
        return -(2 * k * np.tanh(k * self.depth) / self.length) * (self.g * x_n - w**2 * om_n) / (
            s**2 - w**2 + 2j * xi * s * w)

    def moment_coefficient(self, w, damping_ratio=0.0):
        """K(w) [N m/rad], complex: the fluid's moment on the tank about O per radian of
        harmonic roll at w [rad/s]. `damping_ratio` xi_n (a number or one per odd mode)
        damps the modal equations."""
        w = np.asarray(w, float)
        k = self.wavenumbers()
        t = np.tanh(k * self.depth)
        s = self.natural_frequencies()
        x_n, om_n = self.surface_projections()
        xi = np.broadcast_to(np.asarray(damping_ratio, float), s.shape)
        wc = w[..., None]
        modal = (2 * k * t / self.length) * (self.g * x_n - wc**2 * om_n) ** 2 / (
            s**2 - wc**2 + 2j * xi * s * wc)
        return (w**2 * self.stokes_joukowski_inertia() + self.mass * self.g * self.cg_y
                + self.rho * self.breadth * np.sum(modal, axis=-1))


@dataclass
class Ship:
    """The dry ship of crates/ship-roll: inertia I44 + A44, damping B44, restoring C44
    (without the tank fluid's weight), all about O."""
    inertia: float
    added_inertia: float
    damping: float
    restoring: float


def roll_rao(ship: Ship, tank: Tank | None, w, damping_ratio=0.0):
    """Complex roll per unit wave moment [rad/(N m)] at w [rad/s]; tank None: the ship alone
    (its restoring then without any fluid)."""
    w = np.asarray(w, float)
    k = tank.moment_coefficient(w, damping_ratio) if tank else 0.0
    return 1.0 / (ship.restoring - w**2 * (ship.inertia + ship.added_inertia)
                  + 1j * w * ship.damping - k)


def laminar_damping_ratio(tank: Tank, nu: float = 1e-6) -> float:
    """Damping ratio of mode 1 from laminar Stokes layers on the floor and side walls (2D;
    docs/ACCURACY.md derives the rate sigma): xi = sigma / s_1."""
    L, h = tank.length, tank.depth
    k = np.pi / L
    s1 = tank.natural_frequencies()[0]
    sigma = 0.5 * np.sqrt(nu * s1 / 2) * (L / 2 + np.sinh(2 * k * h) / (2 * k) - h) * 4 * k / (
        L * np.sinh(2 * k * h))
    return float(sigma / s1)


class ModalTank:
    """The linear tank in the time domain, stepped like the tank FMU: each communication step
    it follows theta(s) = theta + omega s + alpha s^2 / 2 (the ship's motion at the step's
    start) and returns the mean moment over the step (the FMU's moment.z.mean). A
    deterministic stand-in for the particle tank, to measure the exchange's own step error."""

    def __init__(self, tank: Tank, damping_ratio: float, modes: int = 5):
        self.tank = tank
        n = modes
        k = tank.wavenumbers()[:n]
        self.s = tank.natural_frequencies()[:n]
        x_n, om_n = tank.surface_projections()
        self.x_n, self.om_n = x_n[:n], om_n[:n]
        self.cpl = 2 * k * np.tanh(k * tank.depth) / tank.length
        self.xi = damping_ratio
        self.i_om = tank.stokes_joukowski_inertia()
        self.rb = tank.rho * tank.breadth
        self.beta = np.zeros(n)
        self.beta_dot = np.zeros(n)
        self.moment_mean = self.moment(0.0, 0.0, self.beta, self.beta_dot)

    def _accel(self, th, thdd, b, bd):
        return (-2 * self.xi * self.s * bd - self.s**2 * b
                - self.cpl * (thdd * self.om_n + self.tank.g * th * self.x_n))

    def moment(self, th, thdd, b, bd):
        t = self.tank
        bdd = self._accel(th, thdd, b, bd)
        return (-self.i_om * thdd - self.rb * np.sum(self.om_n * bdd)
                - self.rb * t.g * np.sum(self.x_n * b) + t.mass * t.g * t.cg_y * th)

    def step(self, theta, omega, alpha, h, max_substep=1e-3):
        """Advances over h along the quadratic motion; returns the step's mean moment."""
        m = max(1, int(np.ceil(h / max_substep)))
        dt = h / m
        b, bd = self.beta, self.beta_dot
        total = 0.0

        def f(s, b, bd):
            th = theta + omega * s + alpha * s * s / 2
            return bd, self._accel(th, alpha, b, bd), self.moment(th, alpha, b, bd)

        for j in range(m):
            s0 = j * dt
            k1 = f(s0, b, bd)
            k2 = f(s0 + dt / 2, b + dt / 2 * k1[0], bd + dt / 2 * k1[1])
            k3 = f(s0 + dt / 2, b + dt / 2 * k2[0], bd + dt / 2 * k2[1])
            k4 = f(s0 + dt, b + dt * k3[0], bd + dt * k3[1])
            b = b + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            bd = bd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            total += dt / 6 * (k1[2] + 2 * k2[2] + 2 * k3[2] + k4[2])
        self.beta, self.beta_dot = b, bd
        self.moment_mean = total / h
        return self.moment_mean
