"""Roll RAO of the ship with its anti-roll tank: slosh coupled through the FMUs (the Rust host,
`slosh fmu couple`) against the linear coupled solution of tools/roll_linear.py.

    .venv/bin/python tools/roll_rao.py run --l0 0.006 --out rao6 --jobs 2
    .venv/bin/python tools/roll_rao.py report rao6 [rao10 ...] --png docs/img/roll_rao.png
    .venv/bin/python tools/roll_rao.py steps --ratio 0.7 --out steps07

`run` sweeps the wave frequency over --ratios of the ship's natural roll frequency w_n (with
the frozen fluid), one `slosh fmu couple` per frequency (CSV in --out), wave moment --moment
ramped in over two periods. `report` fits roll = c + a cos wt + b sin wt over the last
--window seconds of each run (the steady response at the forcing frequency), prints the
table against the linear solution (inviscid, and with the laminar damping of the tank's first
mode) and the ship alone, and plots them.
"""
import argparse
import json
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from roll_linear import ModalTank, Ship, Tank, laminar_damping_ratio, roll_rao  # noqa: E402

# The coupled case of docs/COUPLING.md: the ship FMU's defaults and the tank FMU's packaged
# scene (0.6 m tank, 0.06 m of water, roll axis at the bottom centre, breadth 1 m).
SHIP = Ship(inertia=100.0, added_inertia=20.0, damping=10.0, restoring=1850.0)
TANK = Tank(length=0.6, depth=0.06)
# The ship's parameters by their FMU names: every run sets them, so that what runs is the
# SHIP the linear solution is computed for, whatever the FMU's start values.
SHIP_FMU_PARAMS = {"inertia": SHIP.inertia, "addedInertia": SHIP.added_inertia,
                   "damping": SHIP.damping, "restoring": SHIP.restoring}
RATIOS = [0.6, 0.7, 0.8, 0.84, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2, 1.3, 1.4]


def natural_frequency(ship: Ship, tank: Tank) -> float:
    """The ship's roll frequency with the tank's fluid frozen [rad/s]."""
    c = ship.restoring - tank.mass * tank.g * tank.cg_y
    return float(np.sqrt(c / (ship.inertia + ship.added_inertia + tank.rigid_inertia)))


def steady_amplitude(t, x, w, t0):
    """Amplitude and phase of x at w over t >= t0 (least squares on 1, cos wt, sin wt)."""
    sel = t >= t0
    a = np.column_stack([np.ones(sel.sum()), np.cos(w * t[sel]), np.sin(w * t[sel])])
    coef, *_ = np.linalg.lstsq(a, x[sel], rcond=None)
    fit = a @ coef
    resid = float(np.sqrt(np.mean((x[sel] - fit) ** 2)))
    return float(np.hypot(coef[1], coef[2])), float(np.arctan2(-coef[2], coef[1])), resid


def amplitude_scatter(t, x, w, t0, segments=5):
    """Standard error of the steady amplitude from `segments` equal parts of t >= t0 (each
    fitted alone): how much the particle noise and the leftover transient move the figure."""
    edges = np.linspace(t0, t[-1], segments + 1)
    amps = []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (t >= a) & (t <= b)
        amps.append(steady_amplitude(t[sel], x[sel], w, a)[0])
    return float(np.std(amps, ddof=1) / np.sqrt(segments))


def wave_moment_for(w, roll_target, wave_target, xi):
    """The wave moment whose linear response (tank mode damping ratio xi) rolls the ship by
    roll_target or raises the tank's surface at the wall by wave_target, whichever is reached
    first: small amplitude everywhere, the tank's wave included near its resonance."""
    rao = abs(roll_rao(SHIP, TANK, w, xi))
    wave_per_rad = abs(np.sum(TANK.mode_amplitudes(w, xi)))
    return float(min(roll_target / rao, wave_target / (wave_per_rad * rao)))


def parabolic_peaks(ratios, rao):
    """Local maxima of a sampled RAO, each refined by the parabola through log RAO at the
    maximum and its two neighbours: [(ratio, rao)]."""
    x, y = np.asarray(ratios), np.log(np.asarray(rao))
    peaks = []
    for i in range(1, len(x) - 1):
        if y[i - 1] < y[i] > y[i + 1]:
            c = np.polyfit(x[i - 1:i + 2], y[i - 1:i + 2], 2)
            xp = -c[1] / (2 * c[0])
            peaks.append((float(xp), float(np.exp(np.polyval(c, xp)))))
    return peaks


def fitted_damping(ratios, rao, wn):
    """The tank's first-mode damping ratio xi_1 for which the linear RAO fits the measured
    one best (least squares in log RAO, every mode damped alike), and the rms log misfit."""
    w = np.asarray(ratios) * wn
    grid = np.geomspace(1e-3, 1.0, 601)
    misfit = [np.sqrt(np.mean((np.log(np.abs(roll_rao(SHIP, TANK, w, xi))) - np.log(rao)) ** 2))
              for xi in grid]
    i = int(np.argmin(misfit))
    return float(grid[i]), float(misfit[i])


def couple(slosh, stop, h, l0, moment, period, csv, hold=False, tank=None):
    """One `slosh fmu couple` run of SHIP with the tank, wave moment M0 at `period`, the
    roll history to `csv`; the finished process."""
    cmd = [slosh, "fmu", "couple", "--stop", str(stop), "--step", str(h), "--l0", str(l0),
           "--wave-moment", repr(moment), "--wave-period", repr(period), "--csv", str(csv)]
    for name, value in SHIP_FMU_PARAMS.items():
        cmd += ["--ship-param", f"{name}={value!r}"]
    if tank:
        cmd += ["--tank", tank]
    if hold:
        cmd += ["--hold-tank-moment"]
    return subprocess.run(cmd, capture_output=True, text=True)


def run(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    wn = natural_frequency(SHIP, TANK)
    meta = {"l0": args.l0, "step": args.step, "stop": args.stop, "window": args.window,
            "hold": args.hold,
            "wn": wn, "roll_target": args.roll_target, "wave_target": args.wave_target,
            "plan_damping": args.plan_damping, "runs": []}

    def one(ratio):
        period = 2 * np.pi / (ratio * wn)
        moment = args.moment or wave_moment_for(ratio * wn, args.roll_target, args.wave_target,
                                                args.plan_damping)
        csv = out / f"r{ratio:.3f}.csv"
        done = couple(args.slosh, args.stop, args.step, args.l0, moment, period, csv,
                      args.hold, args.tank)
        status = "ok" if done.returncode == 0 else done.stderr.strip().splitlines()[-1]
        print(f"ratio {ratio:.3f}, M0 = {moment:.3f} N m: {status}", flush=True)
        return {"ratio": ratio, "period": period, "moment": moment, "csv": csv.name,
                "status": status}

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        meta["runs"] = list(pool.map(one, args.ratios))
    (out / "sweep.json").write_text(json.dumps(meta, indent=1))
    return 0 if all(r["status"] == "ok" for r in meta["runs"]) else 1


def report(args) -> int:
    xi_lam = laminar_damping_ratio(TANK)
    wn = natural_frequency(SHIP, TANK)
    w_dense = np.linspace(0.55 * wn, 1.45 * wn, 1801)
    curves = {"linear, inviscid": np.abs(roll_rao(SHIP, TANK, w_dense)),
              f"linear, laminar xi1 = {xi_lam:.4f}": np.abs(roll_rao(SHIP, TANK, w_dense, xi_lam)),
              "ship alone": np.abs(roll_rao(SHIP, None, w_dense))}
    for name, r in list(curves.items())[:2]:
        peaks = [i for i in range(1, len(r) - 1) if r[i - 1] < r[i] > r[i + 1]]
        print(f"{name}: peaks at w/wn = " + ", ".join(f"{w_dense[i] / wn:.4f}" for i in peaks))
    sweeps = []
    for d in args.dirs:
        meta = json.loads((Path(d) / "sweep.json").read_text())
        rows = []
        exchange = "held" if meta.get("hold") else "extrapolated"
        print(f"\n{d}: l0 = {meta['l0']} m, h = {meta['step']} s, tank moment {exchange}, "
              f"fit over the last "
              f"{meta['window']} s of {meta['stop']} s; M0 for a roll of {meta['roll_target']} "
              f"rad or a wall wave of {meta['wave_target']} m (linear, xi1 = "
              f"{meta['plan_damping']})")
        print("| w/wn | M0 [N m] | roll [rad] | slosh RAO [rad/(N m)] | linear, laminar "
              "| slosh/linear | linear, inviscid | ship alone | fit residual / amplitude |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r in meta["runs"]:
            if r["status"] != "ok":
                print(f"| {r['ratio']:.3f} | {r['status']} |")
                continue
            a = np.loadtxt(Path(d) / r["csv"], delimiter=",", skiprows=1)
            w = r["ratio"] * wn
            amp, _, resid = steady_amplitude(a[:, 0], a[:, 1], w, meta["stop"] - meta["window"])
            rao = amp / r["moment"]
            lin = abs(roll_rao(SHIP, TANK, w, xi_lam))
            inv = abs(roll_rao(SHIP, TANK, w))
            alone = abs(roll_rao(SHIP, None, w))
            rows.append((r["ratio"], rao))
            print(f"| {r['ratio']:.3f} | {r['moment']:.3g} | {amp:.2e} | {rao:.3e} | {lin:.3e} | {rao / lin:.3f} | {inv:.3e} "
                  f"| {alone:.3e} | {resid / amp:.3f} |")
        ratios, raos = np.array(rows).T
        peaks = parabolic_peaks(ratios, raos)
        xi_fit, misfit = fitted_damping(ratios, raos, wn)
        fit_curve = np.abs(roll_rao(SHIP, TANK, w_dense, xi_fit))
        fit_peaks = [w_dense[i] / wn for i in range(1, len(w_dense) - 1)
                     if fit_curve[i - 1] < fit_curve[i] > fit_curve[i + 1]]
        print("peaks of the sweep (parabola in log RAO through the 3 highest points): "
              + ", ".join(f"w/wn = {p:.4f} (RAO {r:.3e})" for p, r in peaks))
        print(f"the linear solution fitted to the sweep: xi_1 = {xi_fit:.4f} (rms log misfit "
              f"{misfit:.3f}), its peaks at w/wn = " + ", ".join(f"{p:.4f}" for p in fit_peaks))
        sweeps.append((d, meta, rows, fit_curve, xi_fit))
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(8, 5))
        for (name, r), style in zip(curves.items(), ["-", "--", ":"]):
            ax.semilogy(w_dense / wn, r, style, label=name, color="k" if "ship" not in name
                        else "grey")
        for d, meta, rows, fit_curve, xi_fit in sweeps:
            rows = np.array(rows)
            line, = ax.semilogy(rows[:, 0], rows[:, 1], "o-",
                                label=f"slosh, l0 = {meta['l0'] * 1e3:g} mm")
            ax.semilogy(w_dense / wn, fit_curve, "-", lw=0.8, color=line.get_color(),
                        label=f"linear with xi1 = {xi_fit:.3f} fitted to it")
        ax.set_xlabel("wave frequency / ship's natural roll frequency (frozen fluid)")
        ax.set_ylabel("roll amplitude / wave moment [rad/(N m)]")
        ax.set_title("Ship with a tuned anti-roll tank: roll RAO")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(args.png, dpi=110)
        print(f"\nwrote {args.png}")
    return 0


def steps(args) -> int:
    """The same case at several communication steps: the steady roll amplitude at the wave
    frequency (fit over the last --window s) against the smallest step's."""
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    wn = natural_frequency(SHIP, TANK)
    period = args.period or 2 * np.pi / (args.ratio * wn)
    w = 2 * np.pi / period
    moment = args.moment or wave_moment_for(w, args.roll_target, args.wave_target,
                                            args.plan_damping)
    print(f"wave period {period:.4f} s (w/wn = {w / wn:.3f}), M0 = {moment:.4g} N m, "
          f"l0 = {args.l0} m, tank moment {'held' if args.hold else 'extrapolated'}, fit over "
          f"{args.stop - args.window}-{args.stop} s")
    print("| h [ms] | roll amplitude [rad] | vs the smallest h | standard error (5 parts) "
          "| fit residual / amplitude | wall [s] |")
    print("|---|---|---|---|---|---|")
    base = None
    for h in sorted(args.steps):
        csv = out / f"h{h * 1e3:g}ms.csv"
        t0 = time.perf_counter()
        done = couple(args.slosh, args.stop, h, args.l0, moment, period, csv, args.hold)
        wall = time.perf_counter() - t0
        if done.returncode != 0:
            print(f"| {h * 1e3:g} | {done.stderr.strip().splitlines()[-1]} |")
            continue
        a = np.loadtxt(csv, delimiter=",", skiprows=1)
        amp, _, resid = steady_amplitude(a[:, 0], a[:, 1], w, args.stop - args.window)
        err = amplitude_scatter(a[:, 0], a[:, 1], w, args.stop - args.window)
        base = base or amp
        print(f"| {h * 1e3:g} | {amp:.5e} | {100 * (amp / base - 1):+.2f} % | "
              f"{100 * err / amp:.2f} % | {resid / amp:.3f} | {wall:.0f} |", flush=True)
    return 0


def modal_loop(ship_fmu, h, stop, period, moment, damping_ratio, modes=5, extrapolate=True):
    """The ship FMU coupled (fmpy, the Jacobi exchange of fmi/ship_roll.py) to the linear
    tank in the time domain (roll_linear.ModalTank): (t, roll) arrays."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmi"))
    from ship_roll import Fmu
    tank = Tank(TANK.length, TANK.depth, modes=modes)
    modal = ModalTank(tank, damping_ratio, modes)
    ship = Fmu(Path(ship_fmu), "ship")
    ship.set(SHIP_FMU_PARAMS)
    ship.set({"fluid.mass": tank.mass, "fluid.cgX": 0.0, "fluid.cgY": tank.cg_y,
              "fluid.inertia": tank.rigid_inertia, "wave.moment": moment,
              "wave.period": period, "wave.ramp": 2 * period, "rigidFluidOnLhs": True,
              "tankMomentIsMean": True, "extrapolateTankMoment": extrapolate})
    ship.init(stop)
    n = int(round(stop / h))
    t_out, roll = np.empty(n + 1), np.empty(n + 1)
    try:
        for k in range(n + 1):
            theta, omega, alpha, phi = ship.get(["tank.theta", "tank.omega", "tank.alpha", "roll"])
            t_out[k], roll[k] = k * h, phi
            if k == n:
                break
            ship.set({"tank.moment": modal.moment_mean})
            ship.slave.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            modal.step(theta, omega, alpha, h)
    finally:
        ship.close()
    return t_out, roll


def exchange(args) -> int:
    """The exchange's own step error: the ship FMU with the linear tank in the time domain
    (deterministic), at several communication steps, against the exact frequency response
    with the same modes and damping."""
    wn = natural_frequency(SHIP, TANK)
    tank = Tank(TANK.length, TANK.depth, modes=args.modes)
    print(f"linear tank ({args.modes} modes, xi = {args.damping}) with the ship FMU, fmpy, "
          f"fit over the last {args.window} s of {args.stop} s")
    print("| w/wn | tank moment | h [ms] | roll amplitude [rad] | vs exact | vs the smallest h |")
    print("|---|---|---|---|---|---|")
    for ratio in args.ratios:
        w = ratio * wn
        exact = abs(roll_rao(SHIP, tank, w, args.damping)) * args.moment
        for extrapolate in (False, True):
            base = None
            for h in sorted(args.steps):
                t, roll = modal_loop(args.ship, h, args.stop, 2 * np.pi / w, args.moment,
                                     args.damping, args.modes, extrapolate)
                amp, _, _ = steady_amplitude(t, roll, w, args.stop - args.window)
                base = base or amp
                print(f"| {ratio:.2f} | {'extrapolated' if extrapolate else 'held'} "
                      f"| {h * 1e3:g} | {amp:.6e} | {100 * (amp / exact - 1):+.3f} % "
                      f"| {100 * (amp / base - 1):+.3f} % |", flush=True)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="sweep the wave frequency with slosh coupled")
    r.add_argument("--slosh", default="target/release/slosh")
    r.add_argument("--tank", help="the tank FMU (default: slosh fmu couple's)")
    r.add_argument("--l0", type=float, default=0.006)
    r.add_argument("--step", type=float, default=0.01)
    r.add_argument("--stop", type=float, default=50.0)
    r.add_argument("--window", type=float, default=25.0)
    r.add_argument("--moment", type=float, help="one wave moment amplitude for every "
                   "frequency [N m] (default: planned from the targets below)")
    r.add_argument("--roll-target", type=float, default=0.005, help="planned roll [rad]")
    r.add_argument("--wave-target", type=float, default=0.003,
                   help="planned surface elevation at the tank wall [m]")
    r.add_argument("--plan-damping", type=float, default=0.05,
                   help="damping ratio of the tank's modes used to plan M0")
    r.add_argument("--ratios", type=float, nargs="+", default=RATIOS)
    r.add_argument("--jobs", type=int, default=1)
    r.add_argument("--hold", action="store_true", help="hold the tank moment over each step "
                   "(slosh fmu couple --hold-tank-moment) instead of extrapolating it")
    r.add_argument("--out", required=True)
    c = sub.add_parser("steps", help="one case at several communication steps")
    c.add_argument("--slosh", default="target/release/slosh")
    c.add_argument("--l0", type=float, default=0.01)
    c.add_argument("--ratio", type=float, default=0.7, help="wave frequency / w_n")
    c.add_argument("--period", type=float, help="wave period [s] (instead of --ratio)")
    c.add_argument("--moment", type=float, help="wave moment [N m] (default: planned)")
    c.add_argument("--roll-target", type=float, default=0.005)
    c.add_argument("--wave-target", type=float, default=0.003)
    c.add_argument("--plan-damping", type=float, default=0.05)
    c.add_argument("--steps", type=float, nargs="+", default=[0.001, 0.005, 0.01, 0.02])
    c.add_argument("--hold", action="store_true", help="hold the tank moment over each step")
    c.add_argument("--stop", type=float, default=100.0)
    c.add_argument("--window", type=float, default=50.0)
    c.add_argument("--out", required=True)
    x = sub.add_parser("exchange", help="the exchange's step error with the linear tank")
    x.add_argument("--ship", default="target/fmu/ship_roll.fmu")
    x.add_argument("--ratios", type=float, nargs="+", default=[0.7, 0.84, 1.0, 1.15])
    x.add_argument("--steps", type=float, nargs="+", default=[0.001, 0.005, 0.01, 0.02])
    x.add_argument("--moment", type=float, default=1.0)
    x.add_argument("--damping", type=float, default=0.05)
    x.add_argument("--modes", type=int, default=5)
    x.add_argument("--stop", type=float, default=120.0)
    x.add_argument("--window", type=float, default=40.0)
    p = sub.add_parser("report", help="fit the sweeps and compare with the linear solution")
    p.add_argument("dirs", nargs="+")
    p.add_argument("--png")
    args = ap.parse_args(argv)
    return {"run": run, "steps": steps, "exchange": exchange, "report": report}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
