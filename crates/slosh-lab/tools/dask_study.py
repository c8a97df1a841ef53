#!/usr/bin/env python3
"""Run a `slosh study` sweep on a Dask cluster (dask.distributed).

Each run of the sweep is one task: a worker calls `slosh study --run-one SPEC` (the same
binary, which must exist at the same path on every worker) and returns its JSON result.
`slosh study --dask ADDRESS` writes the specs, calls this script, and writes the reports
(CSV, markdown, PNG) from the results, so a Dask sweep gives exactly the local sweep's files.

    python tools/dask_study.py --scheduler tcp://HOST:8786 --slosh /path/to/slosh \
        --specs specs.json --results results.json
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from typing import Any


def run_one(slosh: str, spec: dict[str, Any]) -> dict[str, Any]:
    """One study run on a worker: the slosh CLI, single-threaded, result as a dict."""
    proc = subprocess.run(
        [slosh, "study", "--run-one", json.dumps(spec)],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(
            f"slosh study --run-one failed ({proc.returncode}) for {spec}: {proc.stderr.strip()}"
        )
    return json.loads(proc.stdout)


def run_sweep(client, slosh: str, specs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Submits every spec as a task (pure=False: each is a real run) and gathers the results
    in spec order."""
    futures = client.map(run_one, [slosh] * len(specs), specs, pure=False)
    return client.gather(futures)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scheduler", required=True, help="dask.distributed scheduler address")
    ap.add_argument("--slosh", required=True, help="path of the slosh binary on the workers")
    ap.add_argument("--specs", required=True, help="JSON array of run specs (slosh study --list)")
    ap.add_argument("--results", required=True, help="where to write the JSON array of results")
    a = ap.parse_args(argv)
    from dask.distributed import Client

    with open(a.specs) as f:
        specs = json.load(f)
    with Client(a.scheduler) as client:
        print(
            f"dask_study: {len(specs)} runs on {a.scheduler} "
            f"({len(client.scheduler_info()['workers'])} workers)",
            file=sys.stderr,
        )
        results = run_sweep(client, a.slosh, specs)
    with open(a.results, "w") as f:
        json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
