"""The time-step and tolerance trade: accuracy and cost of the study's reference scenes
against the Courant number C (with `dt_max` lifted: the performance issue's "largest stable
Δt") and against the PPE tolerance.

    python3 tools/courant_sweep.py [--slosh PATH] [--courant 0.05,0.15,0.2,0.3,0.4,0.5]
                                   [--tolerance 1e-6,1e-5,1e-4] [--jobs 2]
                                   [--out slosh-out/courant] [--variant hl-hv]

Each run is one `slosh study --run-one SPEC` (the study's own scenes and error measures,
docs/ACCURACY.md): hydrostatic and linear sloshing and forced sway at l0 = 10 mm (20 rows),
linear sloshing at 5 mm, the dam break at the study's 7.3 mm; each C at tolerance 1e-8, each
tolerance at C = 0.15. Runs are single-threaded, `--jobs` at a time. Writes courant.json (every result) and prints a markdown table: the error measure,
its change from the reference run (C = 0.15, tolerance 1e-8: the study's reference C and the
scenes' default before session 12; the converged preset's default is now 0.3), the steps, the wall time and
its ratio to the reference. The wall times
are of runs sharing the machine `--jobs` at a time: read them as ratios.
"""

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCENES = [
    ("hydrostatic", 0.01),
    ("linear", 0.01),
    ("linear", 0.005),
    ("forced-sway", 0.01),
    ("dambreak", 0.0073),
]


def run_one(slosh, spec):
    out = subprocess.run(
        [slosh, "study", "--run-one", json.dumps(spec)],
        capture_output=True,
        text=True,
        check=False,
    )
    lines = [l for l in out.stdout.splitlines() if l.startswith("{")]
    if out.returncode != 0 or not lines:
        return dict(spec, status=f"failed: {out.stderr.strip()[-300:]}")
    return json.loads(lines[-1])


def fmt(v, spec=".3g"):
    return "—" if v is None else format(v, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--slosh", default=str(REPO / "target" / "release" / "slosh"))
    ap.add_argument("--courant", default="0.05,0.15,0.2,0.3,0.4,0.5")
    ap.add_argument("--tolerance", default="1e-6,1e-5,1e-4")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--variant", default="hl-hv")
    ap.add_argument("--out", default=str(REPO / "slosh-out" / "courant"))
    args = ap.parse_args()
    courants = [float(c) for c in args.courant.split(",")]
    if any(not (0.0 < c <= 0.5) for c in courants):
        sys.exit("--courant: each value must lie in (0, 0.5] (the scene limit)")
    tolerances = [float(t) for t in args.tolerance.split(",") if t]
    if any(not (0.0 < t < 1.0) for t in tolerances):
        sys.exit("--tolerance: each value must lie in (0, 1)")
    if not os.access(args.slosh, os.X_OK):
        sys.exit(f"--slosh {args.slosh}: not an executable (cargo build --release)")
    specs = [
        dict(scene=s, l0=l0, variant=args.variant, tolerance=1e-8, courant=c, dt_max=1.0)
        for s, l0 in SCENES
        for c in courants
    ] + [
        dict(scene=s, l0=l0, variant=args.variant, tolerance=t, courant=0.15, dt_max=1.0)
        for s, l0 in SCENES
        for t in tolerances
        if t != 1e-8
    ]
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        results = list(pool.map(lambda s: run_one(args.slosh, s), specs))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "courant.json").write_text(json.dumps(results, indent=1))
    print(f"# Courant and tolerance sweep ({args.variant}, dt_max lifted), {args.slosh}")
    print()
    print("| scene | l0 [mm] | C | tolerance | status | error measure | error | vs reference [points] | decay [1/s] | steps | wall [s] | wall / reference |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for s, l0 in SCENES:
        rows = [r for r in results if r["scene"] == s and r["l0"] == l0]
        base = next(
            (
                r
                for r in rows
                if r["courant"] == 0.15 and r["tolerance"] == 1e-8 and r.get("status") == "ok"
            ),
            None,
        )
        for r in rows:
            ok = r.get("status") == "ok"
            err = r.get("error") if ok else None
            shift = (
                100.0 * (err - base["error"])
                if ok and base is not None and err is not None and base.get("error") is not None
                else None
            )
            ratio = r["wall_s"] / base["wall_s"] if ok and base is not None else None
            print(
                f"| {s} | {1e3 * l0:g} | {r['courant']:g} | {r['tolerance']:g} | "
                f"{r.get('status', '?')[:60]} | "
                f"{r.get('metric', '—')} | {fmt(None if err is None else 100 * err, '+.2f')} % | "
                f"{fmt(shift, '+.2f')} | {fmt(r.get('decay') if ok else None, '.3f')} | "
                f"{r.get('steps', '—')} | {fmt(r.get('wall_s') if ok else None, '.1f')} | "
                f"{fmt(ratio, '.2f')} |"
            )


if __name__ == "__main__":
    main()
