"""The ship rolling with the sloshing tank (docs/COUPLING.md) in the three hosts: fmpy
(fmi/ship_roll.py), the Rust host (`slosh fmu couple`, the fmi2 C entry points through
libloading) and OSP libcosim (fmi/ship_roll_osp.py with fmi/osp/OspSystemStructure.xml).
Short and coarse (l0 = 0.02 m, 2 s) to keep the suite fast."""

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "fmi"))

import ship_roll  # noqa: E402
import ship_roll_osp  # noqa: E402

L0, STOP, H = 0.02, 2.0, 0.01
SHIP = {"wave.moment": 20.0, "wave.period": 1.6, "wave.ramp": 3.2, "rigidFluidOnLhs": True}


@pytest.fixture(scope="session")
def ship_fmu() -> Path:
    p = REPO / "target" / "fmu" / "ship_roll.fmu"
    if not p.exists():
        pytest.fail(f"{p} is missing: build it with `slosh fmu build-ship` (tests/run-all.sh does it)")
    return p


def fmpy_run(ship_fmu, fmu_path, h=H, stop=STOP):
    res = ship_roll.run(ship_fmu, fmu_path, stop, h, SHIP, {"l0": L0})
    assert res.status == "ok", res.status
    return np.array(res.t), np.array(res.roll), np.array(res.moment)


def test_fmpy_and_the_rust_host_give_the_same_roll(ship_fmu, fmu_path, slosh_bin, tmp_path):
    """Same FMUs, same exchange, same arithmetic: the same roll history to round-off."""
    t, roll, moment = fmpy_run(ship_fmu, fmu_path)
    out = tmp_path / "rust.csv"
    subprocess.run([str(slosh_bin), "fmu", "couple", "--ship", str(ship_fmu), "--tank", str(fmu_path),
                    "--stop", str(STOP), "--step", str(H), "--l0", str(L0), "--wave-moment", "20",
                    "--wave-period", "1.6", "--csv", str(out)], check=True, capture_output=True)
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 0], t, atol=1e-9)
    np.testing.assert_allclose(rows[:, 1], roll, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(rows[:, 2], moment, rtol=1e-12, atol=1e-12)
    # The tank loads the ship: the moment is not zero once the wave has built up.
    assert np.max(np.abs(moment)) > 1.0


def test_osp_agrees_with_fmpy_within_the_step_error(ship_fmu, fmu_path):
    """OSP counts time in integer nanoseconds, so its communication points differ from
    fmpy's by round-off, which the particle solver amplifies over time; over 2 s the two
    agree to 2e-11–4e-11 of the largest roll (measured), where exchanging one step late
    or early would differ by the step error, 1e-2 (fmpy at 10 ms against 5 ms): the test
    holds them to 1e-6, and to less than the step error."""
    t, roll, _ = fmpy_run(ship_fmu, fmu_path)
    rows, status = ship_roll_osp.run(STOP, L0, tank_fmu=fmu_path, ship_fmu=ship_fmu)
    assert status == "ok", status
    osp = np.array(rows)
    assert osp.shape[0] == t.shape[0]
    np.testing.assert_allclose(osp[:, 0], t, atol=1e-9)
    t5, roll5, _ = fmpy_run(ship_fmu, fmu_path, h=H / 2)
    scale = np.max(np.abs(roll))
    osp_diff = np.max(np.abs(osp[:, 1] - roll)) / scale
    step_err = np.max(np.abs(roll5[::2] - roll)) / scale
    print(f"OSP vs fmpy {osp_diff:.2e}, fmpy 10 ms vs 5 ms {step_err:.2e} (of max |roll| {scale:.4f} rad)")
    assert osp_diff < 1e-6 and osp_diff < step_err


def test_the_tank_changes_the_roll(ship_fmu, fmu_path):
    """With the tank the ship rolls otherwise than without it (the wave period is the
    ship's natural period, 1.6 s, near the tank's first mode)."""
    _, roll, _ = fmpy_run(ship_fmu, fmu_path)
    bare = ship_roll.run(ship_fmu, None, STOP, H, SHIP, {})
    assert bare.status == "ok"
    diff = np.max(np.abs(roll - np.array(bare.roll))) / np.max(np.abs(bare.roll))
    assert diff > 0.01, diff


def ship_slave(ship_fmu, name="ship"):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(ship_fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(ship_fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    return s, {v.name: v.valueReference for v in md.modelVariables}


def test_ship_fmu_validates_refuses_bad_values_and_restores_its_state(ship_fmu):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(ship_fmu)) == []
    s, vr = ship_slave(ship_fmu)
    # A parameter the model refuses is named at initialization.
    s.setReal([vr["inertia"]], [-1.0])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    with pytest.raises(Exception):
        s.exitInitializationMode()
    s.freeInstance()

    s, vr = ship_slave(ship_fmu)
    s.setReal([vr["wave.moment"]], [20.0])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    with pytest.raises(Exception):  # NaN input: fmi2Error
        s.setReal([vr["tank.moment"]], [float("nan")])
    with pytest.raises(Exception):  # a fixed parameter after initialization: fmi2Error
        s.setReal([vr["inertia"]], [50.0])
    for k in range(50):
        s.setReal([vr["tank.moment"]], [0.5 * np.sin(k / 7)])
        s.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
    state = s.getFMUstate()
    blob = s.serializeFMUstate(state)

    def run_on(slave, k0):
        out = []
        for k in range(k0, k0 + 50):
            slave.setReal([vr["tank.moment"]], [0.5 * np.sin(k / 7)])
            slave.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            out.append(slave.getReal([vr["roll"], vr["tank.alpha"]]))
        return np.array(out)

    first = run_on(s, 50)
    s.setFMUstate(state)
    again = run_on(s, 50)
    np.testing.assert_array_equal(first, again)
    # In another instance, from the serialized bytes; a flipped byte is refused, and so is a
    # state set before initialization (this FMU restores only once it runs).
    t, vr2 = ship_slave(ship_fmu, "restored")
    with pytest.raises(Exception):
        t.setFMUstate(t.deSerializeFMUstate(blob))
    t.setupExperiment(startTime=0.0)
    t.enterInitializationMode()
    t.exitInitializationMode()
    bad = bytearray(blob)
    bad[0] ^= 0xFF
    with pytest.raises(Exception):
        t.setFMUstate(t.deSerializeFMUstate(bytes(bad)))
    t.setFMUstate(t.deSerializeFMUstate(blob))
    np.testing.assert_array_equal(run_on(t, 50), first)
    s.freeInstance()
    t.freeInstance()


LIGHT = {"wave.moment": 5.0, "wave.period": 1.6, "wave.ramp": 3.2, "inertia": 0.25,
         "addedInertia": 0.0}
# The whole tank moment exchanged and held (the lagged inertia alone, as docs/COUPLING.md's
# stability table; extrapolating a lagged inertia diverges sooner still: at 0.21 s against
# the held moment's 0.26 s, measured with `slosh fmu couple` at I44 = 0.25).
BARE = dict(LIGHT, rigidFluidOnLhs=False, extrapolateTankMoment=False)


def test_a_light_ship_needs_the_frozen_fluid_on_its_left_hand_side(ship_fmu, fmu_path):
    """I_f = 1.12 kg m² (frozen) against I44 + A44 = 0.25: the whole tank moment, one step
    late, makes the loop diverge (measured: the roll rate passes the tank's 100 rad/s input
    limit at 0.26 s), and the tank refuses it; with the frozen fluid on the ship's side the
    same run stays below 0.01 rad (measured 0.0075, the sloshing part extrapolated). The
    sloshing fluid answers the loop's parasitic 4h-period oscillation with less than its
    frozen inertia: with the default solver since session 12 the bare loop diverged at
    I44 = 0.4 (0.32 s) but not at 0.5 within 8 s (earlier solvers: at 1.12 s and 3.61 s),
    so the test's ship is light enough to sit well inside the unstable side."""
    bare = ship_roll.run(ship_fmu, fmu_path, 4.0, H, BARE, {"l0": L0})
    assert bare.status != "ok" and bare.t_last_good < 4.0, bare.status
    # The rows kept up to the stop are the run's own: a run stopped by its stop time at half
    # the time the loop diverged wrote the same rows.
    half = math.floor(bare.t_last_good / 2 / H) * H
    assert half >= 10 * H, bare.t_last_good
    short = ship_roll.run(ship_fmu, fmu_path, half, H, BARE, {"l0": L0})
    assert short.status == "ok"
    np.testing.assert_array_equal(np.array(bare.roll[: len(short.roll)]), np.array(short.roll))
    fixed = ship_roll.run(ship_fmu, fmu_path, 4.0, H, dict(LIGHT, rigidFluidOnLhs=True), {"l0": L0})
    assert fixed.status == "ok", fixed.status
    assert max(abs(r) for r in fixed.roll) < 0.01


def test_a_diverging_loop_stops_cleanly_in_every_host(ship_fmu, fmu_path, slosh_bin, tmp_path):
    """The same diverging loop in the Rust host and in OSP: a non-zero exit (Rust) or a
    stopped status (OSP) that names the last good time, with the rows up to it kept. The
    Rust host stops where fmpy does, to the step (the same calls in the same order); OSP's
    nanosecond time points start the divergence from other round-off, which it amplifies
    (measured at I44 = 0.5 with earlier solvers: OSP stopped at 0.79 s, fmpy at 1.12 s; with
    IC(0) 3.29 and 3.61 s; at I44 = 0.25 with the session-12 defaults both at 0.26 s), so OSP
    is only held to stopping."""
    ref = ship_roll.run(ship_fmu, fmu_path, 4.0, H, BARE, {"l0": L0})
    out = tmp_path / "rust.csv"
    args = [str(slosh_bin), "fmu", "couple", "--ship", str(ship_fmu), "--tank", str(fmu_path),
            "--stop", "4", "--step", str(H), "--l0", str(L0), "--wave-moment", "5",
            "--wave-period", "1.6", "--no-lhs", "--hold-tank-moment", "--ship-param", "inertia=0.25",
            "--ship-param", "addedInertia=0", "--csv", str(out)]
    p = subprocess.run(args, capture_output=True, text=True)
    assert p.returncode != 0
    assert f"last good time {ref.t_last_good} s" in p.stderr, p.stderr
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert rows[-1, 0] == pytest.approx(ref.t_last_good)
    np.testing.assert_allclose(rows[:, 1], ref.roll, rtol=1e-12, atol=1e-15)
    osp, status = ship_roll_osp.run(4.0, L0, tank_fmu=fmu_path, ship_fmu=ship_fmu,
                                    ship_params=BARE)
    assert status.startswith("stopped") and "last good time" in status, status
    assert osp[-1][0] < 4.0
    # Its rows up to the stop are the run's own: an OSP run stopped by its stop time at half
    # the time it diverged wrote the same rows. (Not fmpy's: in this unstable loop the
    # nanosecond round-off grows to 0.06 rad within the first second.)
    half = math.floor(osp[-1][0] / 2 / H) * H
    assert half >= 10 * H, osp[-1][0]
    short, short_status = ship_roll_osp.run(half, L0, tank_fmu=fmu_path, ship_fmu=ship_fmu,
                                            ship_params=BARE)
    assert short_status == "ok", short_status
    np.testing.assert_array_equal(np.array(osp[: len(short)]), np.array(short))


def test_an_initial_heel_places_the_tank_heeled(ship_fmu, fmu_path, slosh_bin, tmp_path):
    """roll0 = 0.05 rad: both hosts hand the ship's initial motion to the tank before it
    leaves Initialization Mode, so the tank starts heeled with a level surface and its first
    moment is the heeled still-water one, (m g y_G + ρ g L³/12) θ0 = 9.36 N·m for the 0.6 m
    tank with 0.06 m of water (measured 9.23 N·m at l0 = 20 mm, −1.4 %: three particle rows
    place the level to a fraction of a row; held to 3 %)."""
    res = ship_roll.run(ship_fmu, fmu_path, 0.1, H, dict(SHIP, roll0=0.05), {"l0": L0})
    assert res.status == "ok", res.status
    m, yg, length = 36.0, 0.03, 0.6
    expected = (m * 9.81 * yg + 1000 * 9.81 * length**3 / 12) * 0.05
    assert abs(res.moment[0] / expected - 1) < 0.03, (res.moment[0], expected)
    out = tmp_path / "rust.csv"
    subprocess.run([str(slosh_bin), "fmu", "couple", "--ship", str(ship_fmu), "--tank", str(fmu_path),
                    "--stop", "0.1", "--step", str(H), "--l0", str(L0), "--wave-moment", "20",
                    "--wave-period", "1.6", "--ship-param", "roll0=0.05", "--csv", str(out)],
                   check=True, capture_output=True)
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 2], res.moment, rtol=1e-12, atol=1e-12)


def test_a_diverging_tank_stops_the_loop_cleanly_in_every_host(ship_fmu, fmu_path, slosh_bin,
                                                                tmp_path):
    """The tank itself fails inside the coupled loop: from t = 0.5 s each host holds the
    tank's roll input at 0.3 rad (a scenario override: OSP's override manipulator, the same
    in fmpy and Rust), the walls jump through the fluid, the tank's solver stops (31 fluid
    particles crossed a wall, at most 10 may) and fmi2DoStep returns fmi2Discard. Every host
    ends the run at the last good time, 0.5 s, says so, and keeps the rows up to it: they
    equal those of the same run without the override."""
    override = [(0.5, "tank.theta", 0.3)]
    clean = ship_roll.run(ship_fmu, fmu_path, 0.5, H, SHIP, {"l0": L0})
    assert clean.status == "ok", clean.status
    res = ship_roll.run(ship_fmu, fmu_path, STOP, H, SHIP, {"l0": L0}, tank_overrides=override)
    assert "discard" in res.status and res.t_last_good == pytest.approx(0.5), res.status
    np.testing.assert_array_equal(res.roll, clean.roll)
    np.testing.assert_array_equal(res.moment, clean.moment)

    out = tmp_path / "rust.csv"
    p = subprocess.run([str(slosh_bin), "fmu", "couple", "--ship", str(ship_fmu), "--tank",
                        str(fmu_path), "--stop", str(STOP), "--step", str(H), "--l0", str(L0),
                        "--wave-moment", "20", "--wave-period", "1.6",
                        "--tank-override", "0.5:tank.theta=0.3", "--csv", str(out)],
                       capture_output=True, text=True)
    assert p.returncode != 0
    assert "returned fmi2Discard; last good time 0.5 s" in p.stderr, p.stderr
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 1], clean.roll, rtol=1e-12, atol=1e-15)
    bad = subprocess.run([str(slosh_bin), "fmu", "couple", "--stop", "1",
                          "--tank-override", "0.5:roll=0.3"], capture_output=True, text=True)
    assert bad.returncode != 0 and "`roll` is not a connected tank input" in bad.stderr

    osp_clean, st = ship_roll_osp.run(0.5, L0, tank_fmu=fmu_path, ship_fmu=ship_fmu)
    assert st == "ok", st
    osp, status = ship_roll_osp.run(STOP, L0, tank_fmu=fmu_path, ship_fmu=ship_fmu,
                                    tank_overrides=override)
    assert status.startswith("stopped") and "last good time 0.5 s" in status, status
    assert osp == osp_clean


def test_tank_overrides_parse_and_bad_ones_are_named():
    assert ship_roll.parse_override("0.5:tank.theta=0.3") == (0.5, "tank.theta", 0.3)
    for text, why in [("x", "expected T:NAME=VALUE"), ("1:roll=2", "`roll` is not a connected"),
                      ("0.5:tank.theta=nan", "finite"), ("-1:tank.x=0", ">= 0")]:
        with pytest.raises(ValueError, match=why):
            ship_roll.parse_override(text)
