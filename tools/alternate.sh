#!/usr/bin/env bash
# Alternated timing of slosh builds on one scene: ROUNDS rounds, each running every binary on
# 1 and 2 threads in turn, so that a change in the machine's load hits all of them alike.
# Prints one line per run (round, threads, binary, wall seconds, stage seconds, load) and the
# medians per binary and thread count. The figures of docs/BENCH.md's session-15 section:
#   tools/alternate.sh 3 /tmp/ab OLD/slosh NEW/slosh
# Each binary needs a distinct file name (copy them aside, e.g. /tmp/slosh_old, /tmp/slosh_new).
# Extra `slosh run` arguments may follow `--`; the default is the 5 mm dam break to 0.5 s.
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: tools/alternate.sh ROUNDS OUTDIR BINARY... [-- RUN ARGS]" >&2
  exit 2
fi
rounds=$1 out=$2
shift 2
bins=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do bins+=("$1"); shift; done
[ "${1:-}" = "--" ] && shift
args=("$@")
[ ${#args[@]} -eq 0 ] && args=(dambreak_2d --l0 0.005 --until 0.5)
mkdir -p "$out"
log="$out/runs.txt"
: > "$log"
for r in $(seq 1 "$rounds"); do
  for t in 1 2; do
    for b in "${bins[@]}"; do
      n=$(basename "$b")
      dir="$out/${n}_t${t}_r$r"
      if ! "$b" run "${args[@]}" -q --threads "$t" --out "$dir" > /dev/null 2> "$out/stderr.txt"; then
        cat "$out/stderr.txt" >&2
        exit 1
      fi
      line=$(python3 - "$dir/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
print(round(s["wall_seconds"], 3), " ".join(f"{k}={v:.3f}" for k, v in s["stage_seconds"].items()))
PY
)
      echo "$r $t $n $line load=$(cut -d' ' -f1 /proc/loadavg)" | tee -a "$log"
    done
  done
done
python3 - "$log" <<'PY'
import statistics, sys
runs = {}
for line in open(sys.argv[1]):
    f = line.split()
    runs.setdefault((f[2], f[1]), []).append(float(f[3]))
print("medians (wall s):")
for (name, threads), walls in sorted(runs.items()):
    print(f"  {name}, {threads} thread(s): {statistics.median(walls):.2f} over {len(walls)} rounds")
PY
