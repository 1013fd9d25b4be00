#!/usr/bin/env bash
# `make bench`, third part: what colloids cost. The paper's densest suspension (suspension-60.toml: 528 colloids,
# 8 641 solvent particles, 881 wall points) against the same walled channel holding solvent only
# (channel-fluid.toml: 20 736 solvent particles), both at rest (no body force, so that the comparison is not about
# the flow speed) and at Δt = 0.005, 2 threads, ROUNDS rounds in alternation, recording off. Reports particle-steps per second and the time per phase; writes
# reports/bench/suspension.json.
# Usage: pipelines/bench/suspension.sh [ROUNDS=3] [STEPS=2000]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-3}; steps=${2:-2000}
bin=target/release/plugflow
out=reports/bench; mkdir -p "$out"
rows=$(mktemp)
off=(--set output.frame_interval=1000000000 --set output.checkpoint_interval=1000000000)
for r in $(seq 1 "$rounds"); do
  for scene in suspension-60 channel-fluid; do
    d=$(mktemp -d)
    "$bin" simulate "pipelines/scenes/$scene.toml" --out "$d" --threads 2 --steps "$steps" --quiet "${off[@]}" \
      --set body_force.force="[0.0, 0.0, 0.0]" --set run.dt=0.005
    python3 -c "
import json; s = json.load(open('$d/summary.json'))
print(json.dumps({'round': $r, 'scene': '$scene', 'particles': s['particles'], 'steps': s['steps'],
  'wall_seconds': s['wall_seconds'], 'particle_steps_per_second': s['particle_steps_per_second'],
  'neighbor_builds': s['neighbor_builds'], 'phase_seconds': s['phase_seconds']}))" >>"$rows"
    rm -rf "$d"
  done
done
python3 - "$rows" "$out/suspension.json" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
res = {"system": "walled 12 x 50 x 12 channel at rest, dt = 0.005, 2 threads", "rows": rows}
for scene in ("suspension-60", "channel-fluid"):
    rs = [r for r in rows if r["scene"] == scene]
    rate = statistics.median(r["particle_steps_per_second"] for r in rs)
    res[scene] = {"particles": rs[0]["particles"], "particle_steps_per_second_median": rate,
                  "phase_seconds_first_round": rs[0]["phase_seconds"], "neighbor_builds": rs[0]["neighbor_builds"]}
    print(f"{scene}: {rs[0]['particles']} particles, {rate / 1e6:.2f} M particle-steps/s (median of {len(rs)}), "
          f"{rs[0]['neighbor_builds']} list builds in {rs[0]['steps']} steps, phases (s): "
          + ", ".join(f"{k} {v:.2f}" for k, v in rs[0]["phase_seconds"].items()))
res["ratio"] = res["suspension-60"]["particle_steps_per_second_median"] / res["channel-fluid"]["particle_steps_per_second_median"]
print(f"suspension / solvent-only channel, particle-steps per second: {res['ratio']:.2f}")
json.dump(res, open(sys.argv[2], "w"), indent=1)
PY
rm -f "$rows"
echo "wrote $out/suspension.json"
