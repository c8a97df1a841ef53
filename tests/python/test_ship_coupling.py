"""The ship rolling with the sloshing tank (docs/COUPLING.md) in the three hosts: fmpy
(fmi/ship_roll.py), the Rust host (`slosh fmu couple`, the fmi2 C entry points through
libloading) and OSP libcosim (fmi/ship_roll_osp.py with fmi/osp/OspSystemStructure.xml).
Short and coarse (l0 = 0.02 m, 2 s) to keep the suite fast."""

import csv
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
    fmpy's by round-off, which the particle solver amplifies; the two must still agree
    more closely than fmpy at 10 ms agrees with fmpy at 5 ms (the co-simulation's own step
    error)."""
    t, roll, _ = fmpy_run(ship_fmu, fmu_path)
    osp = np.array(ship_roll_osp.run(STOP, L0, tank_fmu=fmu_path))
    assert osp.shape[0] == t.shape[0]
    np.testing.assert_allclose(osp[:, 0], t, atol=1e-9)
    t5, roll5, _ = fmpy_run(ship_fmu, fmu_path, h=H / 2)
    scale = np.max(np.abs(roll))
    osp_diff = np.max(np.abs(osp[:, 1] - roll)) / scale
    step_err = np.max(np.abs(roll5[::2] - roll)) / scale
    print(f"OSP vs fmpy {osp_diff:.2e}, fmpy 10 ms vs 5 ms {step_err:.2e} (of max |roll| {scale:.4f} rad)")
    assert osp_diff < step_err


def test_the_tank_changes_the_roll(ship_fmu, fmu_path):
    """With the tank the ship rolls otherwise than without it (the wave period is the
    ship's natural period, 1.6 s, near the tank's first mode)."""
    _, roll, _ = fmpy_run(ship_fmu, fmu_path)
    bare = ship_roll.run(ship_fmu, None, STOP, H, SHIP, {})
    assert bare.status == "ok"
    diff = np.max(np.abs(roll - np.array(bare.roll))) / np.max(np.abs(bare.roll))
    assert diff > 0.01, diff
