#!/usr/bin/env bash
# `make bench`, fourth part: the analysis stage's speed. Records 1 000 frames of 25 056 particles (the standard
# fluid in a 12 × 58 × 12 box, a frame every step: 25 M particle rows, about 1.7 GB of Parquet), then re-bins
# them ROUNDS times with `plugflow analyze bins` (0.5-wide y bins, relative kinetic part: two passes over the
# frames) and reports the seconds and rows per second (target: under 30 s on 2 cores); writes
# reports/bench/analysis.json. The frames live in a temporary directory removed at the end.
# Usage: pipelines/bench/analysis.sh [ROUNDS=3] [FRAMES=1000]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-3}; frames=${2:-1000}
bin=target/release/plugflow
out=reports/bench; mkdir -p "$out"
d=$(mktemp -d); trap 'rm -rf "$d"' EXIT
"$bin" simulate pipelines/scenes/fluid.toml --out "$d/run" --threads 2 --steps "$frames" --quiet \
  --set 'box.lengths=[12.0, 58.0, 12.0]' --set output.frame_interval=1 --set output.checkpoint_interval=100000000 \
  --set output.thermo_interval=100 --set output.equilibration_fraction=0.0
rows=$(mktemp)
for r in $(seq 1 "$rounds"); do
  start=$(date +%s.%N)
  "$bin" analyze bins "$d/run" --width 0.5 --from 0 --out "$d/analysis" 2>/dev/null
  end=$(date +%s.%N)
  echo "{\"round\": $r, \"seconds\": $(echo "$end - $start" | bc)}" >>"$rows"
done
python3 - "$rows" "$d/run/summary.json" "$out/analysis.json" "$(du -sb "$d/run/particles.parquet" | cut -f1)" <<'PY'
import json, statistics, sys
rounds = [json.loads(l) for l in open(sys.argv[1])]
s = json.load(open(sys.argv[2]))
rows = s["recording"]["particle_rows"]
secs = [r["seconds"] for r in rounds]
res = {"particles": s["particles"], "frames": s["recording"]["frames"], "particle_rows": rows,
       "parquet_bytes": int(sys.argv[4]), "rounds": rounds, "median_seconds": statistics.median(secs),
       "rows_per_second": rows / statistics.median(secs), "threads": "polars default (all cores)"}
json.dump(res, open(sys.argv[3], "w"), indent=2)
print(f"analysis: re-binned {res['frames']} frames of {res['particles']} particles ({rows/1e6:.1f} M rows, "
      f"{res['parquet_bytes']/1e9:.2f} GB) in {res['median_seconds']:.1f} s median of {len(secs)} "
      f"({res['rows_per_second']/1e6:.2f} M rows/s): {' '.join(f'{t:.1f}' for t in secs)} s")
PY
