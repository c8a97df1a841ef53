"""The FMU in fmpy 0.3.32: validation, `fmpy simulate` from a CSV of sway motion compared
with the C ABI and with a CLI run, FMU2Slave instances on threads, state rollback and
restore in a fresh process, NaN inputs, and a blow-up that stops cleanly.

Runs are coarse (l0 = 0.02 m: 90 fluid particles) and short (≤ 1 s simulated) to keep the suite fast.
"""

import ctypes
import math
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

L0 = 0.02
H = 0.01
A, T = 0.05, 1.5
INPUTS = ["tank.x", "tank.y", "tank.theta", "tank.vx", "tank.vy", "tank.omega",
          "tank.ax", "tank.ay", "tank.alpha"]
OUTPUTS = ["p.B", "force.x", "force.y", "moment.z"]


def sway(t: float):
    """x = A sin(2πt/T) ramped in over one period, with its derivatives (as the CLI's
    sinusoidal motion with ramp = T)."""
    w = 2 * math.pi / T
    if t < T:
        k = math.pi / T
        r, dr, ddr = 0.5 * (1 - math.cos(k * t)), 0.5 * k * math.sin(k * t), 0.5 * k * k * math.cos(k * t)
    else:
        r, dr, ddr = 1.0, 0.0, 0.0
    s, ds, dds = A * math.sin(w * t), A * w * math.cos(w * t), -A * w * w * math.sin(w * t)
    return r * s, dr * s + r * ds, ddr * s + 2 * dr * ds + r * dds


def kinematics(t: float):
    x, vx, ax = sway(t)
    return [x, 0.0, 0.0, vx, 0.0, 0.0, ax, 0.0, 0.0]


# ---- the C ABI as the reference (the same Rust core, without the FMU layer) -------------------

class Kin(ctypes.Structure):
    _fields_ = [(n, ctypes.c_double) for n in ["x", "y", "theta", "vx", "vy", "omega", "ax", "ay", "alpha"]]


class Overrides(ctypes.Structure):
    _fields_ = [("l0", ctypes.c_double), ("breadth", ctypes.c_double),
                ("variant", ctypes.c_int32), ("frame", ctypes.c_int32), ("threads", ctypes.c_int32)]


def capi_run(lib_path: Path, times, kin_of_t, l0=L0):
    """Steps the bundled fmu_sway scene through the C ABI; returns rows of OUTPUTS after each step."""
    lib = ctypes.CDLL(str(lib_path))
    lib.slosh_create_bundled.restype = ctypes.c_int
    sim = ctypes.c_void_p()
    err = ctypes.create_string_buffer(512)
    ov = Overrides(l0, 0.0, -1, -1, -1)
    rc = lib.slosh_create_bundled(b"fmu_sway", ctypes.byref(ov), ctypes.byref(sim), err, 512)
    assert rc == 0, err.value
    rows = []
    try:
        for t0, t1 in zip(times[:-1], times[1:]):
            assert lib.slosh_set_kinematics(sim, ctypes.byref(Kin(*kin_of_t(t0)))) == 0
            assert lib.slosh_advance_to(sim, ctypes.c_double(t1)) == 0
            p = (ctypes.c_double * 1)()
            f = (ctypes.c_double * 2)()
            m = ctypes.c_double()
            assert lib.slosh_get_probes(sim, p, ctypes.c_size_t(1)) == 0
            assert lib.slosh_get_load(sim, f, ctypes.byref(m)) == 0
            rows.append([p[0], f[0], f[1], m.value])
    finally:
        lib.slosh_free(sim)
    return np.array(rows)


# ---- helpers -------------------------------------------------------------------------------------

def write_sway_csv(path: Path, stop: float):
    t = np.round(np.arange(0.0, stop + H / 2, H), 12)
    with open(path, "w") as f:
        f.write("time," + ",".join(INPUTS) + "\n")
        for ti in t:
            f.write(",".join(repr(float(v)) for v in [ti] + kinematics(float(ti))) + "\n")
    return t


def fmpy_cli() -> list:
    return [sys.executable, "-m", "fmpy.cli"]


class Slave:
    """A manual FMU2Slave loop."""

    def __init__(self, fmu_path, unzipdir, name="tank", l0=L0):
        md = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.setReal([self.vr["l0"]], [l0])
        self.fmu.exitInitializationMode()
        self.t = 0.0
        self.inputs = [self.vr[n] for n in INPUTS]
        self.outputs = [self.vr[n] for n in OUTPUTS]

    def run(self, n):
        rows = []
        for _ in range(n):
            self.fmu.setReal(self.inputs, kinematics(self.t))
            self.fmu.doStep(currentCommunicationPoint=self.t, communicationStepSize=H)
            self.t = round(self.t + H, 12)
            rows.append(self.fmu.getReal(self.outputs))
        return np.array(rows)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture(scope="module")
def unzipdir(fmu_path, tmp_path_factory):
    return extract(str(fmu_path), unzipdir=str(tmp_path_factory.mktemp("fmu")))


# ---- tests ----------------------------------------------------------------------------------------

def test_validate_reports_no_problem(fmu_path):
    assert validate_fmu(str(fmu_path)) == []
    r = subprocess.run(fmpy_cli() + ["validate", str(fmu_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_simulate_from_csv_matches_capi_and_cli(fmu_path, libslosh, slosh_bin, tmp_path):
    stop = 1.0
    t = write_sway_csv(tmp_path / "sway.csv", stop)
    out = tmp_path / "out.csv"
    r = subprocess.run(fmpy_cli() + ["simulate", str(fmu_path), "--input-file", str(tmp_path / "sway.csv"),
                                     "--output-interval", str(H), "--stop-time", str(stop),
                                     "--start-values", "l0", str(L0), "--output-file", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    res = np.genfromtxt(out, delimiter=",", names=True)
    assert len(res) == len(t)
    np.testing.assert_allclose(res["time"], t, atol=1e-9)
    # fmpy's CSV header drops the dots of structured names (p.B -> pB).
    fmu_rows_full = np.column_stack([res[n.replace(".", "")] for n in OUTPUTS])
    fmu_rows = fmu_rows_full[1:]

    # 1. The C ABI with the same kinematics at the same communication points. The FMU adds
    #    only fmpy's handling of time: its communication points and input interpolation
    #    differ from the CSV's by round-off, measured as at most 5.4e-11 absolute, 1.2e-12
    #    relative over this run. The bound (1e-8 relative + 1e-6 absolute) is 4 orders above
    #    that and 6 below the FMU-vs-CLI difference below.
    ref = capi_run(libslosh, list(t), kinematics)
    d = np.abs(fmu_rows - ref)
    print(f"FMU vs C ABI: max |d| = {d.max():.3g}, max rel = {(d / np.maximum(np.abs(ref), 1e-300)).max():.3g}")
    np.testing.assert_allclose(fmu_rows, ref, rtol=1e-8, atol=1e-6)

    # 2. The CLI with the scene's own sinusoidal motion: exact sine inside each step where the
    #    FMU extrapolates x + v s + a s²/2 from each step's start (velocity error ~1e-3
    #    relative), so sub-steps and particle paths differ and the MPS pressure noise decorrelates.
    #    At l0 = 0.02 m (3 particle rows of water) one row is ρ g l0 = 196 Pa and pointwise
    #    p_B differs by up to that much, so 0.1 s means are compared over the first 0.6 s.
    #    Measured: p_B means within 8.4 Pa (levels 50-100 Pa), force.x means within 0.49 N/m
    #    (levels ±7.8 N/m) with the core of the FMU commit; 20.3 Pa and 2.72 N/m after the core
    #    gained the neighbour-count free-surface test (same physics, other particle noise: at
    #    3 rows of water the two runs decorrelate within a wave period, so this comparison is
    #    statistical; the bit-exact check is against the C ABI above). Bounds: 0.25 ρ g l0 =
    #    49 Pa and 5 N/m, about 2× the larger measurement.
    scene = (Path(__file__).resolve().parents[2] / "cases" / "fmu_sway.toml").read_text()
    scene = scene.replace('type = "external"',
                          f'type = "sinusoidal"\ndof = "sway"\namplitude = {A}\nperiod = {T}\nramp = {T}')
    scene = scene.replace("l0 = 0.006", f"l0 = {L0}").replace("end = 10.0", f"end = {stop}")
    scene = scene.replace("output_interval = 0.005", f"output_interval = {H}")
    (tmp_path / "cli.toml").write_text(scene)
    r = subprocess.run([str(slosh_bin), "run", str(tmp_path / "cli.toml"), "--out", str(tmp_path / "cli"), "-q"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    cli = np.genfromtxt(tmp_path / "cli" / "probes.csv", delimiter=",", names=True)
    np.testing.assert_allclose(cli["t"], t, atol=1e-9)

    def windows(x):
        return x[1:61].reshape(6, 10).mean(axis=1)

    dp = np.abs(windows(fmu_rows_full[:, 0]) - windows(cli["p_B"])).max()
    dfx = np.abs(windows(fmu_rows_full[:, 1]) - windows(cli["fx"])).max()
    print(f"FMU vs CLI, 0.1 s means to 0.6 s: max |dp_B| = {dp:.2f} Pa, max |dFx| = {dfx:.3f} N/m")
    assert dp < 0.25 * 1000 * 9.81 * L0, dp
    assert dfx < 5.0, dfx


def test_two_instances_on_two_threads_agree_with_one(fmu_path, unzipdir):
    one = Slave(fmu_path, unzipdir, "one")
    ref = one.run(30)
    one.close()
    results = {}

    def work(k):
        s = Slave(fmu_path, unzipdir, f"thread{k}")
        results[k] = s.run(30)
        s.close()

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for k in range(2):
        np.testing.assert_array_equal(results[k], ref)


RESTORE = r"""
import sys, numpy as np
sys.path.insert(0, sys.argv[1])
from test_fmu import Slave
s = Slave(sys.argv[2], sys.argv[3], "fresh")
state = s.fmu.deSerializeFMUstate(open(sys.argv[4], "rb").read())
s.fmu.setFMUstate(state)
s.t = float(sys.argv[5])
np.save(sys.argv[6], s.run(5))
s.fmu.freeFMUstate(state)
s.close()
"""


def test_state_rollback_and_restore_in_a_fresh_process(fmu_path, unzipdir, tmp_path):
    s = Slave(fmu_path, unzipdir)
    s.run(10)
    state = s.fmu.getFMUstate()
    t_saved = s.t
    a = s.run(5)
    s.fmu.setFMUstate(state)
    s.t = t_saved
    b = s.run(5)
    np.testing.assert_array_equal(a, b)  # bit for bit
    blob = s.fmu.serializeFMUstate(state)
    (tmp_path / "state.bin").write_bytes(bytes(blob))
    s.fmu.freeFMUstate(state)
    s.close()
    r = subprocess.run([sys.executable, "-c", RESTORE, str(Path(__file__).parent), str(fmu_path), unzipdir,
                        str(tmp_path / "state.bin"), repr(t_saved), str(tmp_path / "c.npy")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    np.testing.assert_array_equal(np.load(tmp_path / "c.npy"), a)


def test_nan_input_is_an_error(fmu_path, unzipdir):
    from fmpy.fmi1 import FMICallException
    s = Slave(fmu_path, unzipdir)
    s.run(1)
    with pytest.raises(FMICallException):
        s.fmu.setReal([s.vr["tank.vx"]], [float("nan")])
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=s.t, communicationStepSize=-H)
    s.close()


def test_blow_up_discards_and_stops_cleanly(fmu_path):
    """The roll angle jumps by 1.5 rad at t = 0.1 s with no roll rate (each input within its
    declared range, the set inconsistent): fluid ends up outside the tank, fmi2DoStep
    returns fmi2Discard with fmi2Terminated, and fmpy ends the run at the last good time."""
    t = np.round(np.arange(0.0, 0.5 + H / 2, H), 12)
    rows = [(ti, 0.0 if ti < 0.1 - 1e-9 else 1.5) for ti in t]
    signal = np.array(rows, dtype=[("time", np.float64), ("tank.theta", np.float64)])
    res = simulate_fmu(str(fmu_path), start_values={"l0": L0}, input=signal, output_interval=H,
                       stop_time=0.5, output=["p.B"])
    assert 0.09 < res["time"][-1] < 0.12, res["time"][-1]
    assert np.isfinite(res["p.B"]).all()


# ---- issue 13: model structure, limits, stop time, warm start --------------------------------

def test_model_structure_declares_what_is_true(fmu_path):
    """Outputs depend directly on no input (computed at the end of each step); the initial
    unknowns depend on the tank inputs and the parameters that shape the simulation; every
    bound the FMU enforces is declared. fmpy reads all of it and validates the FMU."""
    assert validate_fmu(str(fmu_path)) == []
    md = read_model_description(str(fmu_path))
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert [u.variable for u in md.outputs] == outputs
    assert all(u.dependencies == [] for u in md.outputs)
    knowns = {v.name for v in md.modelVariables if v.causality == "input"} | {
        "scene", "l0", "variant", "frame", "tank.breadth", "solver.threads", "solver.dtMax"}
    assert [u.variable for u in md.initialUnknowns] == outputs
    for u in md.initialUnknowns:
        assert {d.name for d in u.dependencies} == knowns
    by = {v.name: v for v in md.modelVariables}
    assert float(by["tank.theta"].max) == math.pi / 2 and float(by["tank.theta"].min) == -math.pi / 2
    assert float(by["tank.vx"].max) == 100.0 and float(by["tank.ax"].max) == 9810.0
    assert float(by["l0"].min) == 0.0
    assert float(by["solver.dtMax"].min) == 0.0 and float(by["solver.dtMax"].max) == 1.0
    assert md.generationDateAndTime is None or "T" in md.generationDateAndTime


def test_outputs_unchanged_by_inputs_between_steps(fmu_path, unzipdir):
    s = Slave(fmu_path, unzipdir)
    s.run(3)
    before = s.fmu.getReal(s.outputs)
    s.fmu.setReal(s.inputs, [0.01, -0.02, 0.1, 0.5, -0.3, 0.2, 3.0, -2.0, 1.0])
    assert s.fmu.getReal(s.outputs) == before
    s.close()


def test_out_of_range_input_and_step_past_stop_time_are_errors(fmu_path, unzipdir):
    from fmpy.fmi1 import FMICallException
    s = Slave(fmu_path, unzipdir)
    with pytest.raises(FMICallException):
        s.fmu.setReal([s.vr["tank.vx"]], [1000.0])
    s.close()
    res = simulate_fmu(str(fmu_path), start_values={"l0": L0}, stop_time=0.05, output_interval=H,
                       output=["p.B"])
    assert abs(res["time"][-1] - 0.05) < 1e-12
    md = read_model_description(str(fmu_path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="slosh", instanceName="stop")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0, stopTime=0.02)
    fmu.enterInitializationMode()
    fmu.setReal([s.vr["l0"]], [L0])
    fmu.exitInitializationMode()
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.02)
    with pytest.raises(FMICallException):
        fmu.doStep(currentCommunicationPoint=0.02, communicationStepSize=0.01)
    fmu.terminate()
    fmu.freeInstance()


def test_warm_start_from_a_state_with_simulate_fmu(fmu_path, unzipdir):
    """fmpy's restart (simulate_fmu(fmu_state=…): the state is set right after instantiation
    and the run goes on without initialization) continues bit for bit; the state carries its
    parameters (here l0 = 0.02 m, not the start value)."""
    s = Slave(fmu_path, unzipdir)
    s.run(10)
    blob = bytes(s.fmu.serializeFMUstate(s.fmu.getFMUstate()))
    t_saved = s.t
    want = s.run(5)
    s.close()
    t = np.round(np.arange(t_saved, t_saved + 5 * H + H / 2, H), 12)
    signal = np.array([(ti, *kinematics(float(ti))) for ti in t],
                      dtype=[("time", np.float64)] + [(n, np.float64) for n in INPUTS])
    res = simulate_fmu(str(fmu_path), fmu_state=blob, start_time=t_saved, stop_time=t_saved + 5 * H,
                       input=signal, output_interval=H, output=OUTPUTS)
    got = np.column_stack([res[n] for n in OUTPUTS])[1:]
    # The first step starts at the saved time exactly, with the inputs of the first CSV row:
    # bit for bit. Later fmpy's communication points (start + n·interval) differ from the
    # rounded CSV times by an ulp and its interpolated inputs by round-off: measured 6.2e-14
    # relative over these steps (1.2e-12 in test_simulate_from_csv_matches_capi_and_cli); the
    # bound there (1e-8 relative + 1e-6 absolute) holds here. The Rust host checks the warm
    # start bit for bit on identical inputs (fmu_rust_host.rs).
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-6)


def test_fluid_mass_properties_are_the_fill_and_stay_constant(fmu_path):
    """fluid.* (what a ship model moves to its left-hand side) are those of the 0.6 × 0.06 m
    fill about the roll axis (default: the bottom centre), for tank.breadth, and do not
    follow the sloshing fluid."""
    b = 2.0
    names = ["fluid.mass", "fluid.cgX", "fluid.cgY", "fluid.inertia", "force.x"]
    signal = np.array([(t, *sway(t)) for t in np.arange(0, 1.01, 0.01)],
                      dtype=[("time", float), ("tank.x", float), ("tank.vx", float), ("tank.ax", float)])
    res = simulate_fmu(str(fmu_path), input=signal, stop_time=1.0, output_interval=0.05,
                       start_values={"l0": L0, "tank.breadth": b}, output=names)
    length, depth, rho = 0.6, 0.06, 1000.0
    mass = rho * length * depth * b
    inertia = mass * ((length**2 + depth**2) / 12 + (depth / 2) ** 2)
    assert np.allclose(res["fluid.mass"], mass, rtol=1e-12)
    assert np.allclose(res["fluid.cgX"], 0.0, atol=1e-12)
    assert np.allclose(res["fluid.cgY"], depth / 2, rtol=1e-12)
    assert np.allclose(res["fluid.inertia"], inertia, rtol=1e-12)
    # The fluid does slosh meanwhile: the constant outputs are not a still tank's.
    assert np.max(np.abs(res["force.x"])) > 1.0
