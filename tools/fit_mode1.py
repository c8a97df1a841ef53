"""Mode-1 period and decay from a run's probes.csv (docs/ACCURACY.md "Remedies").

    .venv/bin/python tools/fit_mode1.py OUT_DIR [COLUMN]      # default column fx

Least squares of c + e^{-s(t-t0)} (a cos wt + b sin wt) over t = 1-8 s (linear in c, a, b
for fixed w, s; w and s on a grid, refined three times). T1 = 0.7474 s (linear theory for the
0.4 x 0.3 m tank with a 0.2 m fill). Prints the period error, the decay s and the RMS
residual relative to the signal's standard deviation.
"""
import csv
import sys

import numpy as np

T1 = 0.7474


def main():
    out = sys.argv[1]
    col = sys.argv[2] if len(sys.argv) > 2 else "fx"
    rows = list(csv.DictReader(open(out + "/probes.csv")))
    t = np.array([float(r["t"]) for r in rows])
    y = np.array([float(r[col]) for r in rows])
    keep = (t >= 1.0) & (t <= 8.0)
    t, y = t[keep], y[keep]

    def residual(w, s):
        e = np.exp(-s * (t - t[0]))
        a = np.column_stack([np.ones_like(t), e * np.cos(w * t), e * np.sin(w * t)])
        c, *_ = np.linalg.lstsq(a, y, rcond=None)
        r = y - a @ c
        return r @ r

    w0 = 2 * np.pi / T1
    best = min(
        (residual(w, s), w, s)
        for w in np.linspace(0.9 * w0, 1.1 * w0, 201)
        for s in np.linspace(0.0, 1.0, 101)
    )
    for it in range(3):
        _, w, s = best
        dw, ds = w * 0.002 / (it + 1), 0.01 / (it + 1)
        best = min(
            [best]
            + [
                (residual(ww, ss), ww, ss)
                for ww in np.linspace(w - 5 * dw, w + 5 * dw, 21)
                for ss in np.linspace(max(0.0, s - 5 * ds), s + 5 * ds, 21)
            ]
        )
    v, w, s = best
    print(
        "%s %s: period %+.2f %%, decay %.3f 1/s, relative residual %.3f"
        % (out, col, (2 * np.pi / w / T1 - 1) * 100, s, np.sqrt(v / len(t)) / np.std(y))
    )


if __name__ == "__main__":
    main()
