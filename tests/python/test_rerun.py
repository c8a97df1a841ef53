"""A short run's .rrd file: `rerun rrd verify` passes, and the probe series read back through
rr.experimental.RrdReader equals probes.csv at the output times (the scene's
`time.output_mean`: then each row is the trapezoidal mean of the logged steps over its
interval).

The run is made by tests/run-all.sh with the dev-profile binary:
    cargo run -p slosh-cli --features rerun -- run cases/dambreak_2d.toml --l0 0.02 --until 0.1 \
        --out target/rerun-test --rrd target/rerun-test/run.rrd
SLOSH_RERUN_RUN (default target/rerun-test) points at that output directory.
"""

from __future__ import annotations

import csv
import os
import tomllib
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
RUN_DIR = Path(os.environ.get("SLOSH_RERUN_RUN", ROOT / "target" / "rerun-test"))
RRD = RUN_DIR / "run.rrd"
CSV = RUN_DIR / "probes.csv"
# The scene tests/run-all.sh runs for this file.
SCENE = ROOT / "cases" / "dambreak_2d.toml"

# Pinned in requirements.txt: a missing package is a broken environment, not a skip.
import rerun as rr


@pytest.fixture(autouse=True)
def _recording_exists():
    """The recording is made by tests/run-all.sh; without it every test here fails."""
    if not RRD.is_file():
        pytest.fail(f"{RRD} not found: tests/run-all.sh makes it (slosh run … --rrd)")


def rerun_cli() -> list[str]:
    """The `rerun` CLI of this interpreter's rerun-sdk wheel."""
    exe = Path(sys.executable).parent / "rerun"
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun"]


def test_version_matches_the_crate():
    assert rr.__version__.startswith("0.36."), rr.__version__


def test_rrd_verify_passes():
    out = subprocess.run(rerun_cli() + ["rrd", "verify", str(RRD)], capture_output=True, text=True)
    assert out.returncode == 0, f"rerun rrd verify failed:\n{out.stdout}\n{out.stderr}"


def read_csv() -> dict[str, np.ndarray]:
    with CSV.open() as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    return {name: data[:, k] for k, name in enumerate(header)}


def read_series(entity: str, rrd: Path = RRD) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time [s], value) of a Scalars entity, one per solver step, in time order."""
    store = rr.experimental.RrdReader(rrd).stream().collect()
    table = store.reader(index="sim_time", contents=entity).to_arrow_table()
    col = f"{entity}:Scalars:scalars"
    assert col in table.column_names, table.column_names
    t = table.column("sim_time").to_pylist()
    t = np.array([x.total_seconds() if hasattr(x, "total_seconds") else x / 1e9 for x in t])
    v = np.array([x[0] if x is not None else np.nan for x in table.column(col).to_pylist()])
    order = np.argsort(t)
    return t[order], v[order]


@pytest.mark.parametrize("column,entity", [("p_impact", "/probes/impact"), ("fx", "/force/x"), ("mz", "/moment/z")])
def test_series_equal_probes_csv_at_output_times(column, entity):
    csv_data = read_csv()
    t, v = read_series(entity)
    assert len(t) > len(csv_data["t"]), "scalars are logged every step, more often than the output"
    assert np.all(np.diff(t) > 0), "one value per step, strictly increasing sim_time"
    # Every output time is a solver step (the runner lands on it exactly).
    idx = np.searchsorted(t, csv_data["t"] - 1e-9)
    assert np.all(idx < len(t))
    assert np.allclose(t[idx], csv_data["t"], atol=1e-8, rtol=0), "each output time is logged"
    expected = v[idx]
    if tomllib.loads(SCENE.read_text())["time"].get("output_mean", False):
        # Row k is the mean over (t_{k-1}, t_k] of the steps' values, trapezoidal; row 0 the
        # initial value.
        expected = np.array(
            [v[idx[0]]]
            + [np.trapezoid(v[a : b + 1], t[a : b + 1]) / (t[b] - t[a]) for a, b in zip(idx[:-1], idx[1:])]
        )
        if np.ptp(v) > 0:  # (the impact probe is dry for the whole 0.1 s)
            assert not np.allclose(expected, v[idx]), "the means differ from the samples somewhere"
    # probes.csv keeps 6 decimals.
    np.testing.assert_allclose(expected, csv_data[column], rtol=0, atol=1e-6 + 1e-9 * np.abs(v[idx]).max())


def test_entities_and_clouds():
    store = rr.experimental.RrdReader(RRD).stream().collect()
    table = store.reader(index="step", contents="/tank/fluid").to_arrow_table()
    col = "/tank/fluid:Points2D:positions"
    assert col in table.column_names, table.column_names
    counts = {len(x) for x in table.column(col).to_pylist() if x is not None}
    assert len(counts) == 1 and counts.pop() > 0, "every cloud has all fluid particles"


def blueprint_rows() -> dict[str, dict]:
    """The file's blueprint store: entity path -> {component: last value}."""
    reader = rr.experimental.RrdReader(RRD)
    stores = reader.blueprints()
    assert len(stores) == 1, f"expected one default blueprint, found {stores}"
    rows: dict[str, dict] = {}
    for chunk in reader.stream(store=stores[0]).to_chunks():
        batch = chunk.to_record_batch()
        for k, field in enumerate(batch.schema):
            values = batch.column(k).to_pylist()
            if ":" in field.name and values:
                rows.setdefault(str(chunk.entity_path), {})[field.name.split(":", 1)[1]] = values[-1]
    return rows


def test_default_blueprint_puts_the_tank_view_above_the_plots():
    """What the viewer shows on opening the file, read back without a display: a vertical
    root container holding the 2D tank view first and, below it, a row of time-series views
    (probes, wall load; the solver view present but hidden). Each value is a list of the
    component's instances: [x] for a single value."""
    rows = blueprint_rows()
    root_id = bytes(rows["/viewport"]["root_container"][0]).hex()
    root = rows[f"/container/{root_id[:8]}-{root_id[8:12]}-{root_id[12:16]}-{root_id[16:20]}-{root_id[20:]}"]
    assert root["container_kind"] == [3], "root container is Vertical (rerun ContainerKind 3)"
    top, below = root["contents"]
    assert rows[top]["class_identifier"] == ["2D"] and rows[top]["display_name"] == ["Tank"]
    assert rows[f"{top}/ViewContents"]["query"] == ["/tank/**"]
    assert root["row_shares"][0] > root["row_shares"][1], "the tank view gets the larger share"
    plots = rows[below]
    assert plots["container_kind"] == [2], "the plots sit side by side (Horizontal)"
    views = {rows[v]["display_name"][0]: rows[v] for v in plots["contents"]}
    assert set(views) == {"Probe pressure [Pa]", "Wall load [N/m, N]", "Solver"}, views.keys()
    assert all(v["class_identifier"] == ["TimeSeries"] for v in views.values())
    assert views["Probe pressure [Pa]"]["space_origin"] == ["/probes"]
    assert views["Solver"].get("visible") == [False]
    assert rows["/time_panel"]["timeline"] == ["sim_time"]
