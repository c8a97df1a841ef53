"""What a coupling user pays for resolution: the default scene (case 2's tank, 0.6 x 0.3 m,
0.06 m fill, 50 mm sway at T = 1.5 s) at several l0 and thread counts, each run's seconds per
simulated second against the loads it gives (docs/BENCH.md, "The coupling scene's trade").
Each l0 must divide the tank's 0.6 and 0.3 m (slosh refuses the scene otherwise, and so does
this script); the default list is 5 to 20 particle rows over the fill.

    python3 tools/coupling_trade.py --slosh target/release/slosh --out /tmp/trade \
        [--l0 0.012,0.01,0.0075,0.006,0.004,0.003] [--threads 1,2] [--end 10] [--scene default] \
        [--dt-max S] [--reuse]

--period (1.5 s) and the p_B column are the default scene's; another --scene needs a probe
named B and its own forcing period.

Over the whole forcing periods from --from (2.5 s) to the end it reads, from probes.csv:
  fx1    amplitude of fx's component at the forcing period [N/m] and its phase against the
         tank's displacement x = A sin(2 pi t / T) [deg];
  fx rms the RMS of fx [N/m];
  pB pk  the mean over the periods of each period's highest p_B [Pa] (impact peaks, a noisy
         figure: four 6 mm runs that differ only in round-off and the step cap gave
         2 900 to 5 500 Pa);
and prints each against the finest l0's (threads do not change the numbers: a run gives the
same bits on any thread count). Standard library only.
"""
import argparse
import csv
import json
import math
import os
import subprocess
import sys


def figures(out, period, start):
    t, fx, pb = [], [], []
    with open(os.path.join(out, "probes.csv")) as f:
        for r in csv.DictReader(f):
            t.append(float(r["t"]))
            fx.append(float(r["fx"]))
            pb.append(float(r["p_B"]))
    end = t[-1]
    periods = int((end - start) / period + 1e-9)
    if periods < 1:
        raise SystemExit(f"{out}: no whole forcing period between {start} s and {end} s")
    stop = start + periods * period
    sel = [k for k, tk in enumerate(t) if start - 1e-9 <= tk < stop - 1e-9]
    w = 2.0 * math.pi / period
    c = 2.0 * sum(fx[k] * math.cos(w * t[k]) for k in sel) / len(sel)
    s = 2.0 * sum(fx[k] * math.sin(w * t[k]) for k in sel) / len(sel)
    rms = math.sqrt(sum(fx[k] ** 2 for k in sel) / len(sel))
    peaks = []
    for p in range(periods):
        lo, hi = start + p * period, start + (p + 1) * period
        peaks.append(max(pb[k] for k in sel if lo - 1e-9 <= t[k] < hi - 1e-9))
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    return {
        "status": summary["status"],
        "steps": summary["steps"],
        "s_per_s": summary["wall_seconds"] / summary["t_end"],
        "fluid": summary["particles_fluid"],
        "fx1": math.hypot(c, s),
        "phase": math.degrees(math.atan2(c, s)),
        "fx_rms": rms,
        "pB_peak": sum(peaks) / len(peaks),
        "periods": periods,
        "dropouts": (summary["diagnostics"]["probe_dropout_samples"],
                     summary["diagnostics"]["weight_dropout_samples"],
                     summary["diagnostics"]["samples"]),
    }


def finished(summary, l0, end):
    """Whether `summary` is that of a run at `l0` that reached `end`."""
    try:
        with open(summary) as f:
            s = json.load(f)
    except (OSError, ValueError):
        return False
    return abs(s["l0"] - l0) < 1e-12 and s["t_end"] >= end - 1e-9


def same_text(path, text):
    try:
        with open(path) as f:
            return f.read() == text
    except OSError:
        return False


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--slosh", default="target/release/slosh")
    ap.add_argument("--out", required=True)
    ap.add_argument("--scene", default="default")
    ap.add_argument("--l0", default="0.012,0.01,0.0075,0.006,0.004,0.003")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--end", type=float, default=10.0)
    ap.add_argument("--period", type=float, default=1.5)
    ap.add_argument("--from", dest="start", type=float, default=2.5)
    ap.add_argument("--dt-max", type=float, default=None,
                    help="passed to slosh run --dt-max (the step cap, default the scene's)")
    ap.add_argument("--reuse", action="store_true",
                    help="keep a run in --out that reached --end with the same command")
    a = ap.parse_args()
    l0s = sorted((float(x) for x in a.l0.split(",")), reverse=True)
    threads = [int(x) for x in a.threads.split(",")]
    rows = {}
    for l0 in l0s:
        for th in threads:
            out = os.path.join(a.out, f"l0_{l0:g}_t{th}")
            cmd = [a.slosh, "run", a.scene, "--l0", str(l0), "--until", str(a.end)]
            if a.dt_max is not None:
                cmd += ["--dt-max", str(a.dt_max)]
            cmd += ["--threads", str(th), "-q", "--out", out]
            summary = os.path.join(out, "summary.json")
            # The command a folder's run came from, so that --reuse never takes a run of
            # another scene, binary or step cap.
            made_by = os.path.join(out, "command.txt")
            line = " ".join(cmd)
            if not (a.reuse and finished(summary, l0, a.end) and same_text(made_by, line)):
                for old in (summary, made_by):
                    if os.path.exists(old):
                        os.remove(old)
                done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                      text=True)
                # A run that ends `unhealthy` exits non-zero but has its outputs: it is a row
                # of the table, with its status. Without a summary it is a failure.
                if done.returncode != 0 and not finished(summary, l0, a.end):
                    sys.exit(f"{line} failed: {done.stderr.strip()}")
                with open(made_by, "w") as f:
                    f.write(line)
            rows[(l0, th)] = figures(out, a.period, a.start)
            r = rows[(l0, th)]
            print(f"# l0 = {l0:g} m, {th} thread(s): {r['status']}, {r['s_per_s']:.2f} s per s",
                  file=sys.stderr)
    ref = rows[(l0s[-1], threads[0])]
    print(f"Loads over {ref['periods']} forcing periods from {a.start:g} s; differences against "
          f"l0 = {l0s[-1]:g} m.\n")
    head = "| l0 [mm] | fluid particles | steps | " + " | ".join(
        f"s per simulated s, {th} thread{'s' if th > 1 else ''}" for th in threads)
    print(head + " | fx1 [N/m] | fx1 phase [deg] | fx rms [N/m] | pB peak [Pa] | status "
          "| dropout samples (probe / fy) |")
    print("|" + "---|" * (head.count("|") + 6))
    for l0 in l0s:
        r = rows[(l0, threads[0])]
        times = " | ".join(f"{rows[(l0, th)]['s_per_s']:.2f}" for th in threads)

        def rel(key):
            if l0 == l0s[-1]:
                return f"{r[key]:.1f}"
            return f"{r[key]:.1f} ({100 * (r[key] / ref[key] - 1):+.1f} %)"

        phase = f"{r['phase']:.1f}" if l0 == l0s[-1] else \
            f"{r['phase']:.1f} ({r['phase'] - ref['phase']:+.1f})"
        print(f"| {l0 * 1e3:g} | {r['fluid']} | {r['steps']} | {times} | {rel('fx1')} | {phase} "
              f"| {rel('fx_rms')} | {rel('pB_peak')} | {r['status'].split(':')[0]} "
              f"| {r['dropouts'][0]} / {r['dropouts'][1]} of {r['dropouts'][2]} |")


if __name__ == "__main__":
    main()
