#!/usr/bin/env bash
# The time-step limit of the dense suspension (issue 4): the φ = 0.60 planar channel at F_D = 0.12
# (pipelines/scenes/suspension-60.toml), continued from a developed flow (a checkpoint of that scene) for the same
# simulated time at each Δt. A Δt is stable when the run ends with finite values, the peculiar temperature of
# each species within 5 % of its value at the smallest Δt of the scan, and colloid bounce-backs rare (no warning:
# below 0.05 per near-wall colloid per step); a run past the limit must end with plugflow's stability error,
# which is recorded. (The reference is the smallest Δt, not kT = 1: in the driven suspension the solvent flows
# through the pores of the colloid plug, and that pore-scale flow, which no slab mean removes, adds a few per
# cent to the peculiar temperature at any Δt.)
# Writes reports/dt-scan/dt-scan.csv and dt-scan.md.
# Usage: pipelines/studies/dt-scan.sh CHECKPOINT [TIME=25] [DTS="0.002 0.005 ..."]
set -euo pipefail
cd "$(dirname "$0")/../.."
ckpt=${1:?usage: dt-scan.sh CHECKPOINT [TIME] [DTS]}
time_units=${2:-25}
dts=${3:-"0.002 0.004 0.006 0.008 0.01 0.012 0.015 0.02 0.03"}
bin=${PLUGFLOW:-target/release/plugflow}
out=reports/dt-scan; mkdir -p "$out"
rows=$(mktemp)
for dt in $dts; do
  steps=$(python3 -c "print(round($time_units / $dt))")
  d=$(mktemp -d)
  status=ok
  "$bin" simulate pipelines/scenes/suspension-60.toml --initial "$ckpt" --out "$d" --threads 2 --quiet \
    --set run.dt="$dt" --set run.steps="$steps" --set output.frame_interval=1000000000 \
    --set output.checkpoint_interval=1000000000 --set output.thermo_interval=100 \
    --set output.equilibration_fraction=0.2 2>"$d.stderr" || status=failed
  python3 - "$d" "$dt" "$steps" "$status" >>"$rows" <<'PY'
import json, os, sys
d, dt, steps, status = sys.argv[1], float(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
row = {"dt": dt, "steps": steps, "status": status}
if os.path.exists(f"{d}/summary.json"):
    s = json.load(open(f"{d}/summary.json"))
    row["wall_seconds"] = s["wall_seconds"]
    row["kT_peculiar"] = s["peculiar_temperature"]["mean"]
    for sp in s["species"]:
        if sp.get("temperature"):
            row[f"kT_{sp['name']}"] = sp["temperature"]["mean"]
        row[f"bounce_{sp['name']}_per_particle_step"] = sp["bounce_backs_per_particle_step"]
    row["warnings"] = s["warnings"]
if os.path.exists(f"{d}/error.txt"):
    row["error"] = open(f"{d}/error.txt").read().strip().splitlines()[-1]
# Mean flow velocity of the last thermo row: total x momentum over total mass is not in the thermo series'
# units, so report the x momentum itself.
lines = open(f"{d}/thermo.csv").read().strip().splitlines()
head, last = lines[0].split(","), lines[-1].split(",")
row["last_step"] = int(last[0]); row["px_last"] = float(last[head.index("px")])
print(json.dumps(row))
PY
  rm -rf "$d"
done
python3 - "$rows" "$out" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
out = sys.argv[2]
ref = min((r for r in rows if r["status"] == "ok"), key=lambda r: r["dt"], default={})
def stable(r):
    if r["status"] != "ok": return False
    kts = [(k, v) for k, v in r.items() if k.startswith("kT_") and k != "kT_peculiar"]
    frequent = any("near-wall colloid" in w for w in r.get("warnings", []))
    return all(abs(v / ref[k] - 1) < 0.05 for k, v in kts) and not frequent
for r in rows: r["stable"] = stable(r)
keys = ["dt", "steps", "status", "stable", "kT_fluid", "kT_colloid", "bounce_fluid_per_particle_step",
        "bounce_colloid_per_particle_step", "wall_seconds", "px_last", "error"]
with open(f"{out}/dt-scan.csv", "w") as f:
    f.write(",".join(keys) + "\n")
    for r in rows: f.write(",".join(str(r.get(k, "")).replace(",", ";") for k in keys) + "\n")
ok = [r["dt"] for r in rows if r["stable"]]
limit = max((d for d in ok if all(r["stable"] for r in rows if r["dt"] <= d)), default=None)
with open(f"{out}/dt-scan.md", "w") as f:
    f.write("| Δt | steps | outcome | kT fluid | kT colloid | colloid bounces / particle-step | wall s |\n|---|---|---|---|---|---|---|\n")
    for r in rows:
        outcome = "stable" if r["stable"] else (r.get("error", "out of bounds") if r["status"] != "ok" else "out of bounds")
        f.write(f"| {r['dt']} | {r['steps']} | {outcome} | {r.get('kT_fluid', float('nan')):.4f} | "
                f"{r.get('kT_colloid', float('nan')):.4f} | {r.get('bounce_colloid_per_particle_step', float('nan')):.2e} | "
                f"{r.get('wall_seconds', float('nan')):.1f} |\n")
    f.write(f"\nReference for the temperatures: Δt = {ref.get('dt')}. Largest stable Δt (every smaller one stable "
            f"too): {limit}\n")
print(open(f"{out}/dt-scan.md").read())
PY
