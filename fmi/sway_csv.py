"""Writes a CSV of sway tank motion for `fmpy simulate --input-file`:
x = A sin(2πt/T), ramped in over one period, with its velocity and acceleration.

    python3 fmi/sway_csv.py STOP_TIME [AMPLITUDE] [PERIOD] > sway.csv
"""
import math
import sys

stop = float(sys.argv[1]) if len(sys.argv) > 1 else 5.0
A = float(sys.argv[2]) if len(sys.argv) > 2 else 0.05
T = float(sys.argv[3]) if len(sys.argv) > 3 else 1.5
w, k = 2 * math.pi / T, math.pi / T
print("time,tank.x,tank.vx,tank.ax")
for n in range(int(round(stop / 0.01)) + 1):
    t = round(n * 0.01, 12)
    r, dr, ddr = (0.5 * (1 - math.cos(k * t)), 0.5 * k * math.sin(k * t), 0.5 * k * k * math.cos(k * t)) if t < T else (1.0, 0.0, 0.0)
    s, ds, dds = A * math.sin(w * t), A * w * math.cos(w * t), -A * w * w * math.sin(w * t)
    print(f"{t!r},{r * s!r},{dr * s + r * ds!r},{ddr * s + 2 * dr * ds + r * dds!r}")
