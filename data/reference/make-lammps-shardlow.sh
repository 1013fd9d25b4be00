#!/usr/bin/env bash
# Regenerates lammps-shardlow.json: LAMMPS fix shardlow + nve (lammps-shardlow.in) on the standard DPD fluid,
# three seeds per time step, with the mean kT and pressure over seeds and their standard errors (spread / √3):
# the peer points of the splitting integrator on the time-step chart (issue 14). LAMMPS from PyPI in the venv of
# ../shared/bench/lammps-fluid.sh (PLUGFLOW_LAMMPS_VENV). About 15 minutes on one core.
# Usage: data/reference/make-lammps-shardlow.sh
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
venv=${PLUGFLOW_LAMMPS_VENV:-$HOME/.cache/plugflow/lammps-venv}
if [ ! -e "$venv/lib/libmpi.so.12" ]; then
  python3 -m venv "$venv" >&2
  "$venv/bin/pip" install -q lammps mpich >&2
fi
lmp=$(ls "$venv"/lib/python3*/site-packages/lammps/lmp | head -1)
# LAMMPS_LOGS keeps the logs (and skips the runs already finished there) across calls.
tmp=${LAMMPS_LOGS:-$(mktemp -d)}
mkdir -p "$tmp"
for spec in "0.01 5000 1000" "0.02 2500 500" "0.04 1300 250" "0.05 1000 200"; do
  read -r dt nrun nequil <<<"$spec"
  for seed in 4928459 1234567 7654321; do
    log="$tmp/$dt-$seed.log"
    grep -q "Total wall time" "$log" 2>/dev/null && continue
    LD_LIBRARY_PATH="$venv/lib:${LD_LIBRARY_PATH:-}" OMP_NUM_THREADS=1 "$lmp" -in "$here/lammps-shardlow.in" \
      -log "$log" -screen none -nocite -var dt "$dt" -var nrun "$nrun" -var nequil "$nequil" -var seed "$seed"
  done
done
python3 - "$tmp" "$here/lammps-shardlow.json" <<'PY'
import glob, json, os, re, statistics, sys
tmp, out = sys.argv[1:]
rows = []
for log in sorted(glob.glob(f"{tmp}/*.log")):
    dt, seed = os.path.basename(log)[:-4].split("-")
    txt = open(log).read()
    loop = re.findall(r"Loop time of ([\d.eE+-]+) on \d+ procs for (\d+) steps with (\d+) atoms", txt)[-1]
    vals = [l.split() for l in txt.splitlines() if re.match(r"^\s*\d+(\s+[\d.eE+-]+){4}\s*$", l)]
    rows.append({"dt": float(dt), "seed": int(seed), "steps": int(loop[1]), "particles": int(loop[2]),
                 "loop_seconds": float(loop[0]), "temperature_mean": float(vals[-1][3]),
                 "pressure_mean": float(vals[-1][4])})
runs = []
for dt in sorted({r["dt"] for r in rows}):
    rs = [r for r in rows if r["dt"] == dt]
    t = [r["temperature_mean"] for r in rs]; p = [r["pressure_mean"] for r in rs]
    se = lambda v: statistics.stdev(v) / len(v) ** 0.5
    runs.append({"dt": dt, "seeds": [r["seed"] for r in rs], "steps": rs[0]["steps"],
                 "temperature_mean": statistics.mean(t), "temperature_stderr": se(t),
                 "pressure_mean": statistics.mean(p), "pressure_stderr": se(p),
                 "particle_steps_per_second": statistics.mean(r["particles"] * r["steps"] / r["loop_seconds"] for r in rs),
                 "per_seed": rs})
json.dump({"system": "standard DPD fluid: n = 3, a = 25, gamma = 4.5 (sigma = 3), kT = 1, box 12 x 50 x 12, 21600 particles",
           "code": "LAMMPS (PyPI wheel), atom_style dpd, pair_style dpd/fdt, fix shardlow + fix nve, one thread",
           "runs": runs}, open(out, "w"), indent=1)
PY
[ -n "${LAMMPS_LOGS:-}" ] || rm -rf "$tmp"
