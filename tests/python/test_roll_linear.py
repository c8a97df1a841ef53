"""The linear coupled solution that slosh's roll RAO is validated against (tools/roll_linear.py,
derived in docs/COUPLING.md): each ingredient checked against an independent computation."""
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
from roll_linear import Ship, Tank, laminar_damping_ratio, roll_rao  # noqa: E402

# The coupled case: the packaged scene's fill about its bottom centre, an axis 2 m below the
# floor (cases/roll_axis_below.toml) and one inside the fluid.
TANKS = [Tank(0.6, 0.06), Tank(0.6, 0.06, floor_y=2.0), Tank(0.4, 0.2, floor_y=-0.1)]
SHIP = Ship(inertia=100.0, added_inertia=20.0, damping=10.0, restoring=1850.0)


@pytest.mark.parametrize("tank", TANKS, ids=["bottom", "below", "inside"])
def test_stokes_joukowski_potential_is_harmonic_with_its_neumann_conditions(tank):
    """Laplace inside; d Omega/dn = (r x n)_z = x n_y - y n_x on floor, surface and walls
    (central differences of step e: truncation e^2 Omega'''' ~ 1e-9 here)."""
    L, h, yb = tank.length, tank.depth, tank.floor_y
    e = 1e-5
    rng = np.random.default_rng(1)
    x = rng.uniform(-0.45 * L, 0.45 * L, 20)
    y = yb + rng.uniform(0.05 * h, 0.95 * h, 20)
    om = tank.omega
    lap = (om(x + e, y) + om(x - e, y) + om(x, y + e) + om(x, y - e) - 4 * om(x, y)) / e**2
    assert np.max(np.abs(lap)) < 1e-3
    xs = np.linspace(-0.45 * L, 0.45 * L, 9)
    for y0 in (yb, yb + h):  # d Omega/dy = x on floor and surface
        d = (om(xs, np.full_like(xs, y0 + e)) - om(xs, np.full_like(xs, y0 - e))) / (2 * e)
        np.testing.assert_allclose(d, xs, atol=1e-6 * L)
    ys = yb + np.linspace(0.1, 0.9, 9) * h
    for side in (-1.0, 1.0):  # d Omega/dx = -y on the walls (both normals)
        x0 = np.full_like(ys, side * L / 2)
        d = (om(x0 + e, ys) - om(x0 - e, ys)) / (2 * e)
        np.testing.assert_allclose(d, -ys, atol=1e-6 * max(h, abs(yb) + h))


@pytest.mark.parametrize("tank", TANKS, ids=["bottom", "below", "inside"])
def test_inertia_and_surface_projections_match_quadrature(tank):
    """I_Om from the boundary integral equals rho b times the area integral of |grad Omega|^2
    (Green's identity), and lies below the frozen fluid's inertia (Kelvin's minimum energy:
    the rigid rotation is one of the admissible flows); X_n and Om_n in closed form equal
    their quadrature on the surface."""
    L, h, yb = tank.length, tank.depth, tank.floor_y
    s, w = np.polynomial.legendre.leggauss(160)
    X, Y = np.meshgrid(s * L / 2, yb + (s + 1) * h / 2)
    W = np.outer(w * h / 2, w * L / 2)
    e = 1e-6
    gx = (tank.omega(X + e, Y) - tank.omega(X - e, Y)) / (2 * e)
    gy = (tank.omega(X, Y + e) - tank.omega(X, Y - e)) / (2 * e)
    area = tank.rho * tank.breadth * np.sum(W * (gx**2 + gy**2))
    i_om = tank.stokes_joukowski_inertia()
    assert i_om == pytest.approx(area, rel=1e-6)
    assert 0 < i_om < tank.rigid_inertia
    x_n, om_n = tank.surface_projections()
    xs, wx = s * L / 2, w * L / 2
    surface = tank.omega(xs, np.full_like(xs, yb + h))
    for n in range(4):
        k = (2 * n + 1) * np.pi / L
        c = np.cos(k * (xs + L / 2))
        assert x_n[n] == pytest.approx(np.sum(wx * xs * c), rel=1e-10)
        assert om_n[n] == pytest.approx(np.sum(wx * surface * c), rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("tank", TANKS, ids=["bottom", "below", "inside"])
def test_quasi_static_moment_is_weight_plus_free_surface(tank):
    """w -> 0: K = m g y_G + rho g b L^3 / 12 (the frozen fluid's weight moment and the
    free-surface moment of a surface that stays level), the value cases/roll_axis_below.toml
    is compared with; the modal sum converges like n^-4."""
    k0 = tank.moment_coefficient(1e-5)
    expected = tank.mass * tank.g * tank.cg_y + tank.rho * tank.g * tank.breadth * tank.length**3 / 12
    assert k0.real == pytest.approx(expected, rel=1e-6)
    assert abs(k0.imag) < 1e-9 * expected


def test_frequency_response_matches_the_time_domain_equations():
    """The frequency-domain RAO against a time integration of the equations it was derived
    from (ship + five damped modes + the moment formula of the module docstring), forced at
    0.7 and 1.15 of the natural frequency for 100 s: the amplitudes agree to 1.0e-6 and 6.5e-6
    (RK4 at dt = 4 ms and the leftover transient); the test allows 1e-4."""
    tank = Tank(0.6, 0.06, modes=5)
    xi = 0.05
    k = tank.wavenumbers()
    s = tank.natural_frequencies()
    x_n, om_n = tank.surface_projections()
    cpl = 2 * k * np.tanh(k * tank.depth) / tank.length
    i_om = tank.stokes_joukowski_inertia()
    rb = tank.rho * tank.breadth
    i_ship = SHIP.inertia + SHIP.added_inertia
    c_w = tank.mass * tank.g * tank.cg_y
    # Unknowns theta'', beta_n'' from (state, forcing): the ship equation
    #   I th'' + B th' + C th = M0 sin wt + M,  M = -I_om th'' - rb sum Om_n b_n'' - rb g sum X_n b_n + c_w th
    # and b_n'' = -2 xi s b_n' - s^2 b_n - cpl (th'' Om_n + g th X_n): a linear system each call.
    n = len(s)
    a = np.zeros((n + 1, n + 1))
    a[0, 0] = i_ship + i_om
    a[0, 1:] = rb * om_n
    a[1:, 0] = cpl * om_n
    a[1:, 1:] = np.eye(n)
    a_inv = np.linalg.inv(a)

    def deriv(state, t, w, m0):
        th, thd, b, bd = state[0], state[1], state[2:2 + n], state[2 + n:]
        rhs = np.empty(n + 1)
        rhs[0] = (m0 * np.sin(w * t) - SHIP.damping * thd - SHIP.restoring * th
                  - rb * tank.g * np.sum(x_n * b) + c_w * th)
        rhs[1:] = -2 * xi * s * bd - s**2 * b - cpl * tank.g * th * x_n
        acc = a_inv @ rhs
        return np.concatenate([[thd, acc[0]], bd, acc[1:]])

    wn = np.sqrt((SHIP.restoring - c_w) / (i_ship + tank.rigid_inertia))
    for ratio in (0.7, 1.15):
        w = ratio * wn
        dt, t, state = 4e-3, 0.0, np.zeros(2 + 2 * n)
        period = 2 * np.pi / w
        t_end = 100.0
        hist = []
        while t < t_end - 1e-12:
            k1 = deriv(state, t, w, 1.0)
            k2 = deriv(state + dt / 2 * k1, t + dt / 2, w, 1.0)
            k3 = deriv(state + dt / 2 * k2, t + dt / 2, w, 1.0)
            k4 = deriv(state + dt * k3, t + dt, w, 1.0)
            state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += dt
            if t > t_end - 5 * period:
                hist.append((t, state[0]))
        hist = np.array(hist)
        design = np.column_stack([np.cos(w * hist[:, 0]), np.sin(w * hist[:, 0])])
        coef, *_ = np.linalg.lstsq(design, hist[:, 1], rcond=None)
        amp = np.hypot(*coef)
        assert amp == pytest.approx(abs(roll_rao(SHIP, tank, w, xi)), rel=1e-4), ratio


def test_tuned_tank_gives_two_peaks_and_an_anti_resonance():
    """The tank tuned to the ship (first mode 1.59 s against the ship's 1.61 s) splits the
    ship's single resonance into two peaks either side, with a zero at the tank's inviscid
    first mode; with laminar damping the zero fills in but stays far below the ship alone."""
    tank = Tank(0.6, 0.06)
    s1 = tank.natural_frequencies()[0]
    wn = np.sqrt((SHIP.restoring - tank.mass * tank.g * tank.cg_y)
                 / (SHIP.inertia + SHIP.added_inertia + tank.rigid_inertia))
    assert abs(s1 / wn - 1) < 0.02
    w = np.linspace(0.6 * wn, 1.4 * wn, 4001)
    r = np.abs(roll_rao(SHIP, tank, w, laminar_damping_ratio(tank)))
    peaks = [w[i] / wn for i in range(1, len(w) - 1) if r[i - 1] < r[i] > r[i + 1]]
    assert len(peaks) == 2 and peaks[0] < s1 / wn < peaks[1]
    assert abs(roll_rao(SHIP, tank, s1 * (1 + 1e-12))) < 1e-8 * abs(roll_rao(SHIP, None, s1))
    assert r.min() < 0.05 * abs(roll_rao(SHIP, None, wn))
