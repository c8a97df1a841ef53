"""Forced-sway force amplitude and phase from a run's probes.csv (docs/ACCURACY.md).

    .venv/bin/python tools/fit_sway.py OUT_DIR

`cases/deep_fill_sway.toml`: x = A sin(wt), T = 1.2 s. Least squares of fx over t >= 2.4 s on a
constant, the forcing harmonic and the free mode-1 harmonic (T1 = 0.7474 s), as
`slosh_lab::study::fit_harmonic` does; the amplitude against the linear modal 14.29 N/m and the
phase of the force's forcing harmonic against the displacement's (0 or 180 deg in theory).
"""
import csv
import math
import sys

import numpy as np


def main():
    out = sys.argv[1]
    rows = list(csv.DictReader(open(out + "/probes.csv")))
    t = np.array([float(r["t"]) for r in rows])
    fx = np.array([float(r["fx"]) for r in rows])
    keep = t >= 2.4
    t, fx = t[keep], fx[keep]
    w, w1 = 2 * math.pi / 1.2, 2 * math.pi / 0.7474
    a = np.column_stack(
        [np.ones_like(t), np.cos(w * t), np.sin(w * t), np.cos(w1 * t), np.sin(w1 * t)]
    )
    c, *_ = np.linalg.lstsq(a, fx, rcond=None)
    amp = math.hypot(c[1], c[2])
    phase = math.degrees(math.atan2(c[1], c[2]))
    print(
        "%s: amplitude %.3f N/m (%+.2f %% against 14.29), phase %.1f deg from the displacement's"
        % (out, amp, (amp / 14.29 - 1) * 100, phase)
    )


if __name__ == "__main__":
    main()
