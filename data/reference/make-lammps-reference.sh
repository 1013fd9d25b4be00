#!/usr/bin/env bash
# Regenerates lammps-fluid.json: LAMMPS (../shared/bench/lammps-fluid.sh) on the standard DPD fluid of MODEL.md,
# three independent seeds per time step; the mean over seeds and its standard error (spread / sqrt(3)) are what
# the validation tests compare against. Takes about 5 minutes on 2 cores.
# Usage: data/reference/make-lammps-reference.sh [path/to/shared/bench]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bench=${1:-$here/../../../shared/bench}
out=$here/lammps-fluid.json
tmp=$(mktemp)
for spec in "0.01 4000 1000" "0.04 3000 500"; do
  read -r dt nrun nequil <<<"$spec"
  for seed in 4928459 1234567 7654321; do
    "$bench/lammps-fluid.sh" 2 "$nrun" dt "$dt" nequil "$nequil" seed "$seed" | sed "s/}$/, \"seed\": $seed, \"nequil\": $nequil}/" >>"$tmp"
  done
done
python3 - "$tmp" "$out" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
runs = []
for dt in sorted({r["dt"] for r in rows}):
    rs = [r for r in rows if r["dt"] == dt]
    t = [r["temperature_mean"] for r in rs]; p = [r["pressure_mean"] for r in rs]
    se = lambda v: statistics.stdev(v) / len(v) ** 0.5
    runs.append({"dt": dt, "seeds": [r["seed"] for r in rs], "steps": rs[0]["steps"], "equilibration_steps": rs[0]["nequil"],
                 "temperature_mean": statistics.mean(t), "temperature_stderr": se(t),
                 "pressure_mean": statistics.mean(p), "pressure_stderr": se(p), "per_seed": rs})
json.dump({"system": "standard DPD fluid: n = 3, a = 25, gamma = 4.5, kT = 1, box 12 x 50 x 12, 21600 particles",
           "code": "LAMMPS (PyPI wheel), pair_style dpd, fix nve, via ../shared/bench/lammps-fluid.sh",
           "runs": runs}, open(sys.argv[2], "w"), indent=1)
print(open(sys.argv[2]).read())
PY
rm -f "$tmp"
