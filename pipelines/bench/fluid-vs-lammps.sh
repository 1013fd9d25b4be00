#!/usr/bin/env bash
# `make bench`: particle-steps per second of plugflow on the standard fluid (pipelines/scenes/fluid.toml, 21 600
# particles, Δt = 0.01) at 1 and 2 threads, and of LAMMPS on the same system and threads in the same run, in
# alternation (A B A B) so that drifts in machine speed hit both. Rates are over the equilibrated part of each run
# (LAMMPS: its timed segment after equilibration; plugflow: the steps after its equilibration fraction).
# Prints a table and writes reports/bench/fluid.json. LAMMPS is skipped (and said so) where it cannot be run.
# Usage: pipelines/bench/fluid-vs-lammps.sh [ROUNDS=3] [STEPS=1500]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-3}; steps=${2:-1500}
bin=target/release/plugflow
bench=${PLUGFLOW_SHARED:-../shared}/bench/lammps-fluid.sh
out=reports/bench; mkdir -p "$out"
rows=$(mktemp)
have_lammps=1
if [ ! -x "$bench" ] || ! python3 -c 1 2>/dev/null; then have_lammps=0; echo "LAMMPS peer not available ($bench): plugflow only" >&2; fi
for r in $(seq 1 "$rounds"); do
  for t in 1 2; do
    d=$(mktemp -d)
    # Recording off: this compares the engines; pipelines/bench/recording.sh measures what recording costs.
    "$bin" simulate pipelines/scenes/fluid.toml --out "$d" --threads "$t" --steps "$steps" --quiet \
      --set output.frame_interval=1000000000 --set output.checkpoint_interval=1000000000
    python3 -c "import json,sys; s=json.load(open('$d/summary.json')); print(json.dumps({'code':'plugflow','round':$r,'threads':$t,'particles':s['particles'],'steps':s['steps'],'particle_steps_per_second':s['equilibrated_particle_steps_per_second'],'temperature_mean':s['temperature_mean'],'pressure_mean':s['pressure_mean']}))" >>"$rows"
    rm -rf "$d"
    if [ "$have_lammps" = 1 ]; then
      if ! "$bench" "$t" "$((steps * 4 / 5))" nequil "$((steps / 5))" | python3 -c "import json,sys; d=json.loads(sys.stdin.read()); d['round']=$r; print(json.dumps(d))" >>"$rows"; then
        echo "LAMMPS run failed: plugflow only from here" >&2; have_lammps=0
      fi
    fi
  done
done
python3 - "$rows" "$out/fluid.json" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
res = {"system": "standard DPD fluid, 21600 particles, dt = 0.01", "rows": rows, "summary": []}
print(f"{'threads':>7} {'plugflow Mps/s':>15} {'LAMMPS Mps/s':>13} {'ratio':>6}   (median of rounds; ratio per round)")
for t in (1, 2):
    pf = [r["particle_steps_per_second"] for r in rows if r["code"] == "plugflow" and r["threads"] == t]
    lm = {r["round"]: r["particle_steps_per_second"] for r in rows if r["code"] == "lammps" and r["threads"] == t}
    ratios = [r["particle_steps_per_second"] / lm[r["round"]] for r in rows
              if r["code"] == "plugflow" and r["threads"] == t and r["round"] in lm]
    entry = {"threads": t, "plugflow_median": statistics.median(pf),
             "lammps_median": statistics.median(lm.values()) if lm else None,
             "ratio_median": statistics.median(ratios) if ratios else None, "ratios": ratios}
    res["summary"].append(entry)
    lms = f"{entry['lammps_median']/1e6:13.2f}" if lm else f"{'n/a':>13}"
    rat = f"{entry['ratio_median']:6.2f}  {', '.join(f'{x:.2f}' for x in ratios)}" if ratios else "   n/a"
    print(f"{t:>7} {entry['plugflow_median']/1e6:15.2f} {lms} {rat}")
json.dump(res, open(sys.argv[2], "w"), indent=1)
PY
rm -f "$rows"
echo "wrote $out/fluid.json"
