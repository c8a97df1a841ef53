"""The ship rolling in waves with the sloshing tank in OSP libcosim (libcosimpy 0.0.6), from
fmi/osp/OspSystemStructure.xml: the same case as fmi/ship_roll.py (fmpy) and
`slosh fmu couple` (Rust), with libcosim's fixed-step algorithm exchanging the connected
values every step.

    .venv/bin/python fmi/ship_roll_osp.py --stop 20 --csv roll_osp.csv

The ship's fluid.* parameters are read from the tank FMU first (an fmpy instance of it,
initialized with the same l0), as the fmpy and Rust hosts do.
"""

import argparse
import csv
import sys
import tempfile
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver

HERE = Path(__file__).resolve().parent
FLUID = ["fluid.mass", "fluid.cgX", "fluid.cgY", "fluid.inertia"]


def fluid_of(tank_fmu: Path, l0: float) -> dict:
    """The tank FMU's fluid.* outputs after initialization with `l0`."""
    md = read_model_description(str(tank_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(tank_fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="probe")
    s.instantiate()
    s.setReal([vr["l0"]], [l0])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    values = dict(zip(FLUID, s.getReal([vr[n] for n in FLUID])))
    s.terminate()
    s.freeInstance()
    return values


def run(stop: float, l0: float, structure: Path = HERE / "osp" / "OspSystemStructure.xml",
        tank_fmu: Path = Path("target/fmu/slosh.fmu"), ship_params: dict | None = None,
        ship_fmu: Path = Path("target/fmu/ship_roll.fmu"), tank_overrides=()):
    """Rows (t, roll, tank moment) at every step of the OSP execution, and the status: "ok",
    or where it stopped (the rows up to the last good time are kept). The structure's FMU
    sources are replaced by `ship_fmu` and `tank_fmu` (a copy of the file is run).
    `tank_overrides` (t, input, value): from t on libcosim's override manipulator holds the
    tank's input at value instead of the connected one (fmi/ship_roll.py's, the same)."""
    log_output_level(CosimLogLevel.WARNING)
    text = structure.read_text()
    text = text.replace('source="../../target/fmu/ship_roll.fmu"', f'source="{Path(ship_fmu).resolve()}"')
    text = text.replace('source="../../target/fmu/slosh.fmu"', f'source="{Path(tank_fmu).resolve()}"')
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "OspSystemStructure.xml"
        copy.write_text(text)
        ex = CosimExecution.from_osp_config_file(str(copy))
        return _run(ex, stop, l0, tank_fmu, ship_params, tank_overrides)


def _run(ex, stop, l0, tank_fmu, ship_params, tank_overrides):
    infos = {s.name.decode(): s.index for s in ex.slave_infos()}
    ship, tank = infos["ship"], infos["tank"]
    var = {}
    for idx in (ship, tank):
        var[idx] = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    assert ex.real_initial_value(tank, var[tank]["l0"], l0)
    for name, value in fluid_of(tank_fmu, l0).items():
        assert ex.real_initial_value(ship, var[ship][name], value)
    for name, value in (ship_params or {}).items():
        if isinstance(value, bool):
            assert ex.boolean_initial_value(ship, var[ship][name], value)
        else:
            assert ex.real_initial_value(ship, var[ship][name], float(value))
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    manipulator = CosimManipulator.create_override()
    ex.add_manipulator(manipulator=manipulator)
    pending = sorted(tank_overrides)
    h = 0.01
    rows = []
    status = "ok"
    for k in range(int(round(stop / h)) + 1):
        if k > 0 and not ex.step():
            status = f"stopped: the step from t = {rows[-1][0]} s failed; last good time {rows[-1][0]} s"
            break
        roll = obs.last_real_values(ship, [var[ship]["roll"]])[0]
        moment = obs.last_real_values(tank, [var[tank]["moment.z.mean"]])[0]
        rows.append((round(k * h, 9), roll, moment))
        # Overrides due at this point, for the step from it (as the other hosts).
        while pending and k * h >= pending[0][0] - 1e-9 * h:
            _, name, value = pending.pop(0)
            assert manipulator.slave_real_values(tank, [var[tank][name]], [float(value)])
    ex.stop()
    return rows, status


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stop", type=float, default=20.0)
    ap.add_argument("--l0", type=float, default=0.01)
    ap.add_argument("--csv", type=Path)
    a = ap.parse_args(argv)
    rows, status = run(a.stop, a.l0)
    print(f"OSP: {status}, to t = {rows[-1][0]} s, max |roll| = {max(abs(r[1]) for r in rows):.5f} rad")
    if a.csv:
        with open(a.csv, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "roll", "tank_moment"])
            w.writerows(rows)
    return 0 if status == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
