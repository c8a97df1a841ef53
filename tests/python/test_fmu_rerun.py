"""The FMU's `rerun` parameter through fmpy: a run writes an .rrd that `rerun rrd verify`
accepts, whose probe series holds one value per solver step and, at every communication
point, exactly the value the FMU returned to fmpy.

tests/run-all.sh packages the FMU with the slosh binary of its rerun-feature build
(`target/debug/slosh fmu build`; by hand: `cargo run -p slosh-cli --features rerun -- fmu build`).
"""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from fmpy import simulate_fmu

from test_fmu import H, INPUTS, L0, kinematics
from test_rerun import read_series, rerun_cli

import rerun as rr  # pinned in requirements.txt: missing is a failure, not a skip


def sway_input(stop: float) -> np.ndarray:
    t = np.round(np.arange(0.0, stop + H / 2, H), 12)
    rows = [tuple([float(ti)] + kinematics(float(ti))) for ti in t]
    return np.array(rows, dtype=[("time", np.float64)] + [(n, np.float64) for n in INPUTS])


def test_fmu_run_with_rerun_parameter_writes_a_valid_rrd(fmu_path, tmp_path):
    rrd = tmp_path / "fmu.rrd"
    stop = 0.3
    try:
        res = simulate_fmu(str(fmu_path), stop_time=stop, output_interval=H, step_size=H,
                           input=sway_input(stop), output=["p.B", "force.x"],
                           start_values={"l0": L0, "rerun": str(rrd), "rerun.cloudInterval": 0.1})
    except Exception as e:  # fmpy raises on fmi2Error; say why, the FMU's log names the cause
        pytest.fail(f"fmpy run with rerun = {rrd} failed: {e} "
                    "(an FMU packaged without the rerun feature refuses the parameter; "
                    "package it with `cargo run -p slosh-cli --features rerun -- fmu build`)")
    assert rrd.is_file() and rrd.stat().st_size > 0
    out = subprocess.run(rerun_cli() + ["rrd", "verify", str(rrd)], capture_output=True, text=True)
    assert out.returncode == 0, f"rerun rrd verify failed:\n{out.stdout}\n{out.stderr}"

    t, p = read_series("/probes/B", rrd)
    assert np.all(np.diff(t) > 0), "one value per solver step, strictly increasing sim_time"
    comm = res["time"][1:]
    assert len(t) >= len(comm), "at least one solver step per communication step"
    # Each communication point ends a solver step: the recorded value there is the output.
    idx = np.searchsorted(t, comm - 1e-9)
    assert np.all(idx < len(t))
    np.testing.assert_allclose(t[idx], comm, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(p[idx], res["p.B"][1:])
    _, fx = read_series("/force/x", rrd)
    np.testing.assert_array_equal(fx[idx], res["force.x"][1:])

    # Particle clouds: the initial state, the first step at or after 0.1 s and 0.2 s, and the
    # final state at 0.3 s (rerun.cloudInterval = 0.1 s).
    store = rr.experimental.RrdReader(rrd).stream().collect()
    table = store.reader(index="step", contents="/tank/fluid").to_arrow_table()
    clouds = [x for x in table.column("/tank/fluid:Points2D:positions").to_pylist() if x is not None]
    assert len(clouds) == 4, len(clouds)


def test_a_negative_cloud_interval_is_refused(fmu_path, tmp_path):
    with pytest.raises(Exception):
        simulate_fmu(str(fmu_path), stop_time=0.02, output_interval=H, step_size=H,
                     input=sway_input(0.02), output=["p.B"],
                     start_values={"l0": L0, "rerun": str(tmp_path / "x.rrd"),
                                   "rerun.cloudInterval": -1.0})
    assert not (tmp_path / "x.rrd").exists(), "nothing is recorded when the parameter is refused"
