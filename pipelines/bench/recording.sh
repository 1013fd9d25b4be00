#!/usr/bin/env bash
# `make bench`, second part: what recording costs. The standard fluid (21 600 particles) on 2 threads, with the
# default recording (a frame every output.frame_interval = 500 steps, a checkpoint every 10 000) and with none,
# in alternation, ROUNDS times. Reports the loop's wall time of each, the overhead, and the bytes per
# particle-frame of particles.parquet and trajectory.mcap; writes reports/bench/recording.json.
# Usage: pipelines/bench/recording.sh [ROUNDS=3] [STEPS=5000]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-3}; steps=${2:-5000}
bin=target/release/plugflow
out=reports/bench; mkdir -p "$out"
rows=$(mktemp)
for r in $(seq 1 "$rounds"); do
  for mode in on off; do
    d=$(mktemp -d)
    sets=()
    if [ "$mode" = off ]; then sets=(--set output.frame_interval=1000000000 --set output.checkpoint_interval=1000000000); fi
    "$bin" simulate pipelines/scenes/fluid.toml --out "$d" --threads 2 --steps "$steps" --quiet "${sets[@]}"
    python3 -c "
import json; s = json.load(open('$d/summary.json')); rec = s['recording']
print(json.dumps({'round': $r, 'recording': '$mode', 'wall_seconds': s['wall_seconds'], 'particles': s['particles'],
  'steps': s['steps'], 'frames': rec['frames'], 'particle_rows': rec['particle_rows'],
  'parquet_bytes': rec['particles_parquet_bytes'], 'mcap_bytes': rec['trajectory_mcap_bytes'],
  'fraction_of_loop': rec['fraction_of_loop']}))" >>"$rows"
    rm -rf "$d"
  done
done
python3 - "$rows" "$out/recording.json" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
on = [r for r in rows if r["recording"] == "on"]
off = {r["round"]: r for r in rows if r["recording"] == "off"}
overheads = [r["wall_seconds"] / off[r["round"]]["wall_seconds"] - 1 for r in on]
frames_rows = on[0]["particle_rows"]
fractions = [r["fraction_of_loop"] for r in on]
res = {"system": "standard DPD fluid, 21600 particles, 2 threads, frame every 500 steps", "rows": rows,
       "overhead_median": statistics.median(overheads), "overheads": overheads,
       "recording_fraction_of_loop_median": statistics.median(fractions),
       "parquet_bytes_per_particle_frame": on[0]["parquet_bytes"] / frames_rows,
       "mcap_bytes_per_particle_frame": on[0]["mcap_bytes"] / frames_rows}
print(f"time spent recording, measured inside the loop: {100 * res['recording_fraction_of_loop_median']:.1f} % "
      f"of the loop (median; rounds {', '.join(f'{100 * f:.1f} %' for f in fractions)})")
print(f"loop time with recording / without - 1 (median of {len(overheads)} rounds, noisy on a shared machine): "
      f"{100 * res['overhead_median']:.1f} % (rounds: {', '.join(f'{100 * o:.1f} %' for o in overheads)})")
print(f"bytes per particle-frame: particles.parquet {res['parquet_bytes_per_particle_frame']:.1f}, "
      f"trajectory.mcap {res['mcap_bytes_per_particle_frame']:.1f} ({on[0]['frames']} frames of {on[0]['particles']})")
json.dump(res, open(sys.argv[2], "w"), indent=1)
PY
rm -f "$rows"
echo "wrote $out/recording.json"
