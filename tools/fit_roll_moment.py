"""The moment about the roll axis of a slowly rolled tank (cases/roll_axis_below.toml) against
its quasi-static value: fits M = k theta over the steady part (after the ramp) of probes.csv
(output_mean rows: the mean over the interval before t) and prints k beside
k_qs = m g y_G + rho g b L^3/12 + I_f w^2 (weight moment of the frozen fluid, free-surface
moment, rigid inertia at the forcing frequency w).

    .venv/bin/python tools/fit_roll_moment.py DIR [DIR ...]
"""
import sys

import numpy as np

L, DEPTH, RHO, G = 0.6, 0.06, 1000.0, 9.81
AXIS_Y = -2.0
AMP, PERIOD, RAMP, INTERVAL = 0.01, 8.0, 8.0, 0.05

m = RHO * L * DEPTH
y_g = DEPTH / 2 - AXIS_Y
i_f = m * ((L**2 + DEPTH**2) / 12 + y_g**2)
w = 2 * np.pi / PERIOD
k_qs = m * G * y_g + RHO * G * L**3 / 12 + i_f * w**2
print(f"quasi-static k = {k_qs:.1f} N m/rad (weight {m * G * y_g:.1f}, free surface "
      f"{RHO * G * L**3 / 12:.1f}, inertia {i_f * w**2:.1f})")
for d in sys.argv[1:]:
    a = np.loadtxt(f"{d}/probes.csv", delimiter=",", skiprows=1)
    t = a[:, 0] - INTERVAL / 2
    sel = t > RAMP
    theta = AMP * np.sin(w * t[sel])
    mz = a[sel, -1]
    k = float(theta @ mz / (theta @ theta))
    resid = np.sqrt(np.mean((mz - k * theta) ** 2))
    print(f"{d}: k = {k:.1f} N m/rad ({100 * (k / k_qs - 1):+.1f} %), residual rms {resid:.2f} N m")
