"""Still-water probe means and scatter from a deep-fill run's probes.csv (docs/ACCURACY.md).

    .venv/bin/python tools/still_water.py OUT_DIR

For the 0.4 m tank with a 0.2 m fill and probes L05, L10, L15 (left wall, 5/10/15 cm up) and
bottom: the mean over t >= 1 s of each against rho g (h - y), its standard deviation as a share
of rho g h, and the vertical load fy against the water's weight.
"""
import csv
import statistics as st
import sys

RHO, G, H, L = 1000.0, 9.81, 0.2, 0.4


def main():
    out = sys.argv[1]
    rows = [r for r in csv.DictReader(open(out + "/probes.csv")) if float(r["t"]) >= 1.0]
    parts = []
    for name, y in [("L05", 0.05), ("L10", 0.10), ("L15", 0.15), ("bottom", 0.0)]:
        v = [float(r["p_" + name]) for r in rows]
        parts.append(
            "%s %+.2f %% sd %.2f %%"
            % (name, (st.mean(v) / (RHO * G * (H - y)) - 1) * 100, st.pstdev(v) / (RHO * G * H) * 100)
        )
    fy = [float(r["fy"]) for r in rows]
    weight = RHO * G * H * L
    parts.append("fy %+.2f %% sd %.2f %%" % ((-st.mean(fy) / weight - 1) * 100, st.pstdev(fy) / weight * 100))
    print(out, "  ".join(parts))


if __name__ == "__main__":
    main()
