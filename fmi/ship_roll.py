"""A ship rolling in waves with a sloshing tank: the ship FMU (`slosh fmu build-ship`) and
the tank FMU (`slosh fmu build`) coupled two-way in fmpy, and the same ship without the tank.

    .venv/bin/python fmi/ship_roll.py --stop 20 --step 0.01 --csv roll.csv --png roll.png

Each communication step (Jacobi: both FMUs step from t with the values exchanged at t) the
ship's tank motion (tank.theta, tank.omega, tank.alpha, ...) goes to the tank's inputs and
the tank's moment about the roll axis (`moment.z.mean`, the step's mean) to the ship's
`tank.moment`. Before the run the tank's fluid.mass, fluid.cgX, fluid.cgY and
fluid.inertia set the ship's parameters of the same names, so the ship carries the frozen
fluid on its left-hand side and only the sloshing part is exchanged late
(docs/COUPLING.md). A tank that stops (fmi2Discard) ends the run at its last good time;
every row up to it is kept.
"""

import argparse
import csv
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

TANK_MOTION = ["x", "y", "theta", "vx", "vy", "omega", "ax", "ay", "alpha"]
FLUID = ["fluid.mass", "fluid.cgX", "fluid.cgY", "fluid.inertia"]


class Fmu:
    """One FMU2Slave with its variables by name."""

    def __init__(self, path: Path, name: str):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate()

    def set(self, values: dict):
        for name, value in values.items():
            if name not in self.vr:
                raise SystemExit(f"{self.md.modelName}: no variable `{name}`")
            kind = self.types[name]
            if kind == "Real":
                self.slave.setReal([self.vr[name]], [float(value)])
            elif kind == "Integer":
                self.slave.setInteger([self.vr[name]], [int(value)])
            elif kind == "Boolean":
                self.slave.setBoolean([self.vr[name]], [bool(value)])
            else:
                self.slave.setString([self.vr[name]], [str(value)])

    def get(self, names):
        return self.slave.getReal([self.vr[n] for n in names])

    def enter_init(self, stop: float):
        self.slave.setupExperiment(startTime=0.0, stopTime=stop)
        self.slave.enterInitializationMode()

    def init(self, stop: float):
        self.enter_init(stop)
        self.slave.exitInitializationMode()

    def close(self):
        try:
            self.slave.terminate()
        except Exception:  # a stopped instance is already terminated
            pass
        self.slave.freeInstance()


@dataclass
class Result:
    """The roll history: one row per communication point."""
    t: list = field(default_factory=list)
    roll: list = field(default_factory=list)
    moment: list = field(default_factory=list)
    status: str = "ok"
    t_last_good: float = 0.0


def parse_override(text: str) -> tuple[float, str, float]:
    """`T:NAME=VALUE` -> (T, NAME, VALUE); NAME one of the connected tank inputs."""
    try:
        t, rest = text.split(":", 1)
        name, value = rest.split("=", 1)
        t, value, name = float(t), float(value), name.strip()
    except ValueError:
        raise ValueError(f"tank override `{text}`: expected T:NAME=VALUE") from None
    if name not in [f"tank.{m}" for m in TANK_MOTION]:
        raise ValueError(f"tank override `{text}`: `{name}` is not a connected tank input")
    if not (math.isfinite(t) and t >= 0 and math.isfinite(value)):
        raise ValueError(f"tank override `{text}`: the time must be >= 0, both finite")
    return t, name, value


def run(ship_fmu: Path, tank_fmu: Path | None, stop: float, h: float, ship_params: dict,
        tank_params: dict, moment_output: str = "moment.z.mean",
        tank_overrides: list[tuple[float, str, float]] = ()) -> Result:
    """Runs the ship (with the tank when `tank_fmu` is given) to `stop` in steps of `h`.
    `moment_output` is the tank output given to the ship (the ship subtracts its frozen
    fluid along the same motion: its parameter tankMomentIsMean follows it).
    `tank_overrides` (t, input, value): from communication point t on the tank's input is
    held at value instead of the ship's (a scenario override, as OSP's manipulator; a fault
    injection for testing the loop)."""
    if moment_output not in ("moment.z.mean", "moment.z"):
        raise ValueError(f"moment_output must be moment.z.mean or moment.z, got {moment_output}")
    for o in tank_overrides:
        if o[1] not in [f"tank.{m}" for m in TANK_MOTION]:
            raise ValueError(f"tank override {o}: `{o[1]}` is not a connected tank input")
    steps = stop / h
    if abs(steps - round(steps)) > 1e-9 * max(steps, 1.0):
        raise ValueError(f"stop {stop} is not a whole number of steps h = {h}")
    ship_params = dict(ship_params, tankMomentIsMean=(moment_output == "moment.z.mean"))
    ship = Fmu(ship_fmu, "ship")
    tank = Fmu(tank_fmu, "tank") if tank_fmu else None
    res = Result()
    try:
        # Both in Initialization Mode first: the tank's frozen fluid goes to the ship's
        # left-hand side (docs/COUPLING.md), and the ship's initial motion (roll0, rollRate0)
        # places the tank's initial state, before either leaves it.
        if tank:
            tank.set(tank_params)
            tank.enter_init(stop)
            ship.set(dict(zip(FLUID, tank.get(FLUID))))
        ship.set(ship_params)
        ship.enter_init(stop)
        if tank:
            motion = ship.get([f"tank.{m}" for m in TANK_MOTION])
            tank.set(dict(zip([f"tank.{m}" for m in TANK_MOTION], motion)))
            tank.slave.exitInitializationMode()
        ship.slave.exitInitializationMode()
        n = int(round(stop / h))
        for k in range(n + 1):
            t = k * h
            motion = ship.get([f"tank.{m}" for m in TANK_MOTION])
            moment = tank.get([moment_output])[0] if tank else 0.0
            res.t.append(t)
            res.roll.append(ship.get(["roll"])[0])
            res.moment.append(moment)
            res.t_last_good = t
            if k == n:
                break
            if tank:
                inputs = dict(zip([f"tank.{m}" for m in TANK_MOTION], motion))
                for t_from, name, value in tank_overrides:
                    if t >= t_from - 1e-9 * h:
                        inputs[name] = value
                tank.set(inputs)
                ship.set({"tank.moment": moment})
            # fmpy raises on a status other than fmi2OK (fmi2Discard when a model stops).
            ship.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            if tank:
                tank.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
    except Exception as e:  # keep every row computed before the stop
        res.status = f"stopped after t = {res.t_last_good} s: {e}"
    finally:
        ship.close()
        if tank:
            tank.close()
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ship", type=Path, default=Path("target/fmu/ship_roll.fmu"))
    ap.add_argument("--tank", type=Path, default=Path("target/fmu/slosh.fmu"))
    ap.add_argument("--stop", type=float, default=20.0, help="simulated time [s]")
    ap.add_argument("--step", type=float, default=0.01, help="communication step [s]")
    ap.add_argument("--l0", type=float, default=0.01, help="tank particle spacing [m]")
    ap.add_argument("--wave-moment", type=float, default=20.0, help="wave roll moment amplitude [N m]")
    ap.add_argument("--wave-period", type=float, default=1.6, help="wave period [s]")
    ap.add_argument("--no-lhs", action="store_true",
                    help="exchange the whole tank moment (rigidFluidOnLhs = false)")
    ap.add_argument("--hold-tank-moment", action="store_true",
                    help="hold the received tank moment over each step instead of "
                         "extrapolating it (extrapolateTankMoment = false)")
    ap.add_argument("--tank-override", action="append", default=[], metavar="T:NAME=VALUE",
                    help="hold a tank input at VALUE from time T on (repeatable)")
    ap.add_argument("--csv", type=Path, help="write t, roll with and without the tank")
    ap.add_argument("--png", type=Path, help="plot roll with and without the tank")
    a = ap.parse_args(argv)
    ship_params = {"wave.moment": a.wave_moment, "wave.period": a.wave_period,
                   "wave.ramp": 2 * a.wave_period, "rigidFluidOnLhs": not a.no_lhs,
                   "extrapolateTankMoment": not a.hold_tank_moment}
    tank_params = {"l0": a.l0}
    try:
        overrides = [parse_override(o) for o in a.tank_override]
    except ValueError as e:
        ap.error(str(e))
    with_tank = run(a.ship, a.tank, a.stop, a.step, ship_params, tank_params,
                    tank_overrides=overrides)
    bare = run(a.ship, None, a.stop, a.step, ship_params, {})
    print(f"with the tank: {with_tank.status}, max |roll| = "
          f"{max(abs(r) for r in with_tank.roll):.5f} rad to t = {with_tank.t_last_good} s")
    print(f"without it:    {bare.status}, max |roll| = {max(abs(r) for r in bare.roll):.5f} rad")
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "roll_with_tank", "tank_moment", "roll_without_tank"])
            for i, t in enumerate(bare.t):
                if i < len(with_tank.t):
                    w.writerow([t, with_tank.roll[i], with_tank.moment[i], bare.roll[i]])
                else:
                    w.writerow([t, "", "", bare.roll[i]])
    if a.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(9, 4))
        ax.plot(bare.t, bare.roll, label="ship without tank", lw=1)
        ax.plot(with_tank.t, with_tank.roll, label="ship with the sloshing tank", lw=1)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("roll [rad]")
        ax.legend()
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(a.png, dpi=120)
    return 0 if with_tank.status == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
