#!/usr/bin/env bash
# `make bench`, scaling part (issue 17): the standard fluid (pipelines/scenes/fluid.toml: n = 3, Δt = 0.01) in cubic
# boxes of 5 000 to 500 000 particles, on one and two threads, recording off, ROUNDS rounds (sizes and thread counts
# alternate within a round, so that a drift of the machine's speed hits every row alike). Each run takes about the same
# number of particle-steps (STEPS_TIMES_N, at least 100 steps), so that every row is timed over a few seconds. Reports
# particle-steps per second over the equilibrated part (the steps after the scene's equilibration fraction), the
# list's pairs per particle and builds per step, and the phase seconds per million particle-steps, so that a cost per
# particle-step that is not flat shows in which phase it grows. Writes reports/bench/scaling.json.
# Usage: pipelines/bench/scaling.sh [ROUNDS=2] [STEPS_TIMES_N=30000000]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-2}; work=${2:-30000000}
bin=${PLUGFLOW_BIN:-target/release/plugflow}
out=reports/bench; mkdir -p "$out"
rows=$(mktemp)
off=(--set output.frame_interval=1000000000 --set output.checkpoint_interval=1000000000)
# Edge lengths (r_c) of boxes holding 3·L³ particles: 5 184, 20 577, 52 728, 164 616 and 499 125.
edges=(12 19 26 38 55)
for r in $(seq 1 "$rounds"); do
  for l in "${edges[@]}"; do
    n=$((3 * l * l * l))
    steps=$((work / n)); [ "$steps" -lt 100 ] && steps=100; [ "$steps" -gt 5000 ] && steps=5000
    for t in 1 2; do
      d=$(mktemp -d)
      "$bin" simulate pipelines/scenes/fluid.toml --out "$d" --threads "$t" --steps "$steps" --quiet "${off[@]}" \
        --set "box.lengths=[$l,$l,$l]"
      python3 -c "
import json; s = json.load(open('$d/summary.json'))
print(json.dumps({'round': $r, 'edge': $l, 'threads': $t, 'particles': s['particles'], 'steps': s['steps'],
  'particle_steps_per_second': s['equilibrated_particle_steps_per_second'],
  'pairs_per_particle': s['neighbor_pairs_per_particle'], 'builds_per_step': s['neighbor_builds'] / s['steps'],
  'phase_seconds': s['phase_seconds']}))" >>"$rows"
      rm -rf "$d"
    done
  done
done
python3 - "$rows" "$out/scaling.json" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
res = {"system": "standard DPD fluid (n = 3, dt = 0.01) in cubic boxes, recording off", "rows": rows, "summary": []}
phases = ["neighbor", "pair_forces", "gather", "integrate"]
print(f"{'particles':>9} {'threads':>7} {'M ps/s':>7} {'ns/ps':>6} {'pairs/p':>7} {'builds/step':>11}   "
      + "  ".join(f"{p} ns/ps" for p in phases) + "   (medians of rounds)")
for edge in sorted({r["edge"] for r in rows}):
    for t in (1, 2):
        rs = [r for r in rows if r["edge"] == edge and r["threads"] == t]
        rate = statistics.median(r["particle_steps_per_second"] for r in rs)
        work = [r["particles"] * r["steps"] for r in rs]
        # Phase seconds cover the whole run (the equilibration too): per particle-step of the whole run.
        per = {p: statistics.median(r["phase_seconds"][p] / w * 1e9 for r, w in zip(rs, work)) for p in phases}
        e = {"edge": edge, "threads": t, "particles": rs[0]["particles"], "steps": rs[0]["steps"],
             "particle_steps_per_second_median": rate, "rates": [r["particle_steps_per_second"] for r in rs],
             "pairs_per_particle": rs[0]["pairs_per_particle"], "builds_per_step": rs[0]["builds_per_step"],
             "phase_ns_per_particle_step": per}
        res["summary"].append(e)
        print(f"{e['particles']:>9} {t:>7} {rate / 1e6:7.2f} {1e9 / rate:6.0f} {e['pairs_per_particle']:7.2f} "
              f"{e['builds_per_step']:11.3f}   " + "  ".join(f"{per[p]:{len(p) + 6}.0f}" for p in phases))
json.dump(res, open(sys.argv[2], "w"), indent=1)
PY
rm -f "$rows"
echo "wrote $out/scaling.json"
