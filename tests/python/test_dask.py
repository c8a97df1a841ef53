"""The study's Dask path (issue 5): a LocalCluster bound to 127.0.0.1 runs the smoke sweep
(three tiny runs) through `slosh study --dask`, and the results equal local runs of the same
specs (each run is single-threaded and deterministic)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "crates" / "slosh-lab" / "tools"))


def slosh_bin() -> Path:
    """The slosh binary `cargo test --all-targets` built (dev profile), or $SLOSH_BIN."""
    if os.environ.get("SLOSH_BIN"):
        return Path(os.environ["SLOSH_BIN"])
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "debug" / "slosh"


def finished(status: str) -> bool:
    """Reached its end: `ok`, or `unhealthy: …` (src/runner.rs UNHEALTHY) naming dropouts."""
    return status == "ok" or (status.startswith("unhealthy: ") and "dropouts" in status)


@pytest.fixture(scope="module")
def cluster():
    # Pinned in requirements.txt: a missing package is a broken environment, not a skip.
    import dask.distributed as distributed

    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    ) as c:
        yield c


def test_smoke_sweep_through_dask_matches_local_runs(cluster, tmp_path):
    exe = slosh_bin()
    assert exe.exists(), f"{exe} not built (run cargo test --all-targets first)"
    assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
    out = tmp_path / "study"
    subprocess.run(
        [
            str(exe), "study", "--smoke", "--dask", cluster.scheduler_address,
            "--python", sys.executable, "--out", str(out),
        ],
        check=True,
        cwd=ROOT,
    )
    results = json.loads((out / "study.json").read_text())
    assert len(results) == 3
    # Finished runs (the health check may flag a sample of the 3-row case 1: it says so in
    # the status, which must then name the dropouts).
    assert all(finished(r["status"]) for r in results), results
    csv = (out / "study.csv").read_text().splitlines()
    assert csv[0].startswith("scene,l0,variant,tolerance,courant")
    assert len(csv) == 4
    assert (out / "pareto_case1.png").read_bytes()[1:4] == b"PNG"
    # The same specs run locally give the same error figures, bit for bit.
    specs = json.loads(
        subprocess.run([str(exe), "study", "--smoke", "--list"], check=True,
                       capture_output=True, text=True).stdout
    )
    for spec, remote in zip(specs, results):
        local = json.loads(
            subprocess.run([str(exe), "study", "--run-one", json.dumps(spec)], check=True,
                           capture_output=True, text=True).stdout
        )
        assert local["scene"] == remote["scene"] == spec["scene"]
        assert local["error"] == remote["error"] and local["error2"] == remote["error2"]
        assert local["steps"] == remote["steps"]


def test_driver_maps_runs_and_reports_a_failing_run(cluster):
    from dask.distributed import Client

    import dask_study

    exe = str(slosh_bin())
    with Client(cluster.scheduler_address) as client:
        spec = {"scene": "case1", "l0": 0.02, "variant": "sl-sv", "tolerance": 1e-8,
                "courant": 0.15, "dt_max": 1.0}
        [r] = dask_study.run_sweep(client, exe, [spec])
        assert finished(r["status"]) and r["metric"] == "rms_p_over_2rhogh"
        assert 0 < r["error"] < 0.05
        # A spec the CLI cannot read fails the task with the CLI's message.
        bad = dict(spec, scene="no-such-scene")
        with pytest.raises(RuntimeError, match="run-one"):
            dask_study.run_sweep(client, exe, [bad])
