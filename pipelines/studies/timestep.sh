#!/usr/bin/env bash
# The time-step study (issue 14), two systems:
#
# `timestep.sh fluid [OUT=data/timestep] [TIME=120]`: the standard DPD fluid (pipelines/scenes/fluid.toml in a
# periodic 10³ box, 3 000 particles) in equilibrium for TIME τ at each integrator and Δt, one frame per τ, each run
# analysed by `analyze fluid`; one row per run in OUT/fluid.csv: kT (kinetic), pressure, configurational kT, the
# self-diffusion coefficient, and the largest deviation of g(r) (bins of 0.05) from the smallest-Δt
# velocity-Verlet run: relative (and in combined standard errors) where g_ref ≥ 0.5, absolute at any r;
# OUT/rdf/NAME.csv keeps each g(r).
#
# `timestep.sh suspension [START_CHECKPOINT] [OUT] [TIME=200]`: the developed φ = 0.60 planar flow at F_D = 0.12 (the
# final checkpoint of the sensitivity pipeline's paper-planar-p60-f120 run, 2 000 τ, steady from 905 τ) continued
# for TIME τ at each integrator and Δt, each run analysed like the paper-scale runs (analyze channel with the
# pipeline's settings), one row per run in OUT/suspension.csv:
#   integrator, dt, status (ok / failed), reason, steps, wall seconds, CPU seconds per τ, plug velocity ± error,
#   layer thickness b/σ_c ± error, fluid and colloid kT (peculiar, thermo rows after the first tenth).
#
# `timestep.sh equilibrium [OUT=data/timestep] [TIME=100]`: the paper's suspension in equilibrium (the interactions
# of pipelines/scenes/suspension-equilibrium.toml at φ = 0.60 in a periodic 15³ box: 248 colloids, 4 038 solvent
# particles; no walls, no flow), from one state equilibrated 20 τ by velocity Verlet at Δt = 0.005, for TIME τ at
# each integrator and Δt (shardlow-subN: the splitting with N colloid substeps); both species must hold kT = 1,
# so each row's kT − 1 is the time step's error alone. One row per run in OUT/equilibrium.csv: integrator, dt,
# status, reason, steps, wall seconds, CPU seconds per τ, fluid and colloid kT (thermo rows after the first tenth,
# eight-block errors).
# Runs that exist with a summary are kept (delete OUT/runs/NAME to redo one). One thread per run.
set -euo pipefail
system=${1:?usage: timestep.sh fluid|suspension ...}; shift
bin=${BIN:-target/release/plugflow}
# The [integrator] table of `name`, for a scene that has its own removed.
integrator_table() {
  case $1 in
    velocity-verlet) printf 'kind = "groot-warren"\nlambda = 0.5' ;;
    groot-warren-0.65) printf 'kind = "groot-warren"\nlambda = 0.65' ;;
    shardlow) printf 'kind = "shardlow"' ;;
    shardlow-baoab) printf 'kind = "shardlow"\norder = "baoab"' ;;
    shardlow-sub*) printf 'kind = "shardlow"\ncolloid_substeps = %s' "${1#shardlow-sub}" ;;
  esac
}
# `simulate_once RUN SCENE DT STEPS [ARGS...]`: SCENE at DT for STEPS into RUN (kept if it finished before), one
# frame and thermo row per τ (THERMO_PER_TAU rows); a failure is left in RUN.log for the table.
simulate_once() {
  local run=$1 scene=$2 dt=$3 steps=$4; shift 4
  [ -f "$run/summary.json" ] && return 0
  local frame; frame=$(python3 -c "print(max(1, round(1.0 / $dt)))")
  local thermo; thermo=$(python3 -c "print(max(1, round(1.0 / ($dt * ${THERMO_PER_TAU:-1}))))")
  echo "timestep: $(basename "$run") ($steps steps)" >&2
  rm -rf "$run"
  "$bin" simulate "$scene" --out "$run" --threads 1 --quiet "$@" \
    --set "run.dt=$dt" --set "run.steps=$steps" --set "output.frame_interval=$frame" \
    --set "output.thermo_interval=$thermo" --set "output.checkpoint_interval=$steps" 2> "$run.log" || true
}
# `scene_with SCENE NAME OUT`: SCENE with the integrator NAME in place of its own.
scene_with() {
  awk '/^\[integrator\]/{skip=1; next} /^\[/{skip=0} !skip' "$1" > "$3"
  printf '\n[integrator]\n%b\n' "$(integrator_table "$2")" >> "$3"
}

if [ "$system" = fluid ]; then
  out=${1:-data/timestep}
  time=${2:-120}
  mkdir -p "$out/runs/fluid" "$out/rdf" "$out/scenes"
  plan=(
    "velocity-verlet|0.0025 0.005 0.01 0.02 0.03 0.04 0.05 0.06 0.08"
    "groot-warren-0.65|0.01 0.02 0.04 0.06 0.08"
    "shardlow|0.01 0.02 0.03 0.04 0.05 0.06 0.08 0.1"
    "shardlow-baoab|0.01 0.02 0.03 0.04 0.05 0.06 0.08"
  )
  for entry in "${plan[@]}"; do
    IFS='|' read -r name dts <<<"$entry"
    s="$out/scenes/fluid-$name.toml"
    scene_with pipelines/scenes/fluid.toml "$name" "$s"
    for dt in $dts; do
      run="$out/runs/fluid/$name-dt$dt"
      simulate_once "$run" "$s" "$dt" "$(python3 -c "print(round($time / $dt))")" \
        --set 'box.lengths=[10.0, 10.0, 10.0]' --set "output.sample_interval=1"
      if [ -f "$run/summary.json" ] && [ ! -f "$run/analysis/fluid.json" ]; then
        "$bin" analyze fluid "$run" --bin 0.05 --out "$run/analysis" 2>> "$run.log" || true
      fi
      [ -f "$run/analysis/rdf.csv" ] && cp "$run/analysis/rdf.csv" "$out/rdf/$name-dt$dt.csv"
    done
  done
  python3 - "$out" "${plan[@]}" <<'PY'
import csv, json, os, sys
out, plan = sys.argv[1], [e.split("|") for e in sys.argv[2:]]
ref_name = f"{plan[0][0]}-dt{plan[0][1].split()[0]}"
def rdf(name):
    p = f"{out}/rdf/{name}.csv"
    return [(float(r["r"]), float(r["g"]), float(r["g_err"])) for r in csv.DictReader(open(p))] if os.path.exists(p) else None
ref = rdf(ref_name)
rows = []
for name, dts in plan:
    for dt in dts.split():
        run = f"{out}/runs/fluid/{name}-dt{dt}"
        row = {"integrator": name, "dt": dt}
        if not os.path.exists(f"{run}/analysis/fluid.json"):
            log = open(run + ".log").read().strip().splitlines() if os.path.exists(run + ".log") else []
            reason = next((l for l in reversed(log) if l.startswith("error")), log[-1] if log else "no summary")
            row |= {"status": "failed", "reason": reason.replace(",", ";")}
            rows.append(row); continue
        s = json.load(open(f"{run}/summary.json")); f = json.load(open(f"{run}/analysis/fluid.json"))
        tau = s["steps"] * float(dt)
        row |= {"status": "ok", "reason": "", "steps": s["steps"], "wall_seconds": round(s["wall_seconds"], 2),
                "cpu_seconds_per_tau": round(s["wall_seconds"] * s["threads"] / tau, 4),
                "kt": s["temperature_mean"], "kt_err": s["temperature_stderr"],
                "pressure": s["pressure_mean"], "pressure_err": s["pressure_stderr"],
                "kt_conf": f["kt_configurational"]["mean"], "kt_conf_err": f["kt_configurational"]["err"],
                "diffusion": f["diffusion"]["mean"], "diffusion_err": f["diffusion"]["err"]}
        g = rdf(f"{name}-dt{dt}")
        if ref and g:
            # Relative where g(r) is not small (g_ref ≥ 0.5: r ≳ 0.48), absolute everywhere.
            dev = [(abs(b[1] - a[1]) / a[1], abs(b[1] - a[1]) / max((a[2] ** 2 + b[2] ** 2) ** 0.5, 1e-12), a[0])
                   for a, b in zip(ref, g) if a[1] >= 0.5]
            worst = max(dev)
            row |= {"rdf_max_rel_dev": worst[0], "rdf_max_dev_sigma": worst[1], "rdf_max_dev_r": worst[2],
                    "rdf_max_abs_dev": max(abs(b[1] - a[1]) for a, b in zip(ref, g))}
        rows.append(row)
keys = ["integrator", "dt", "status", "reason", "steps", "wall_seconds", "cpu_seconds_per_tau", "kt", "kt_err",
        "pressure", "pressure_err", "kt_conf", "kt_conf_err", "diffusion", "diffusion_err", "rdf_max_rel_dev",
        "rdf_max_dev_sigma", "rdf_max_dev_r", "rdf_max_abs_dev"]
with open(f"{out}/fluid.csv", "w", newline="") as fh:
    w = csv.DictWriter(fh, keys); w.writeheader(); w.writerows(rows)
print(f"timestep: wrote {out}/fluid.csv", file=sys.stderr)
PY
  exit 0
fi

# `kt_row RUN NAME DT STATUS`: the CSV row of a run's species temperatures and cost (the suspension's columns
# after the channel's).
kt_columns() {
  python3 - "$@" <<'PY'
import csv, json, os, sys
run, dt = sys.argv[1], float(sys.argv[2])
s = json.load(open(f"{run}/summary.json"))
rows = list(csv.DictReader(open(f"{run}/thermo.csv")))[1:]
rows = rows[len(rows) // 10:]
def stats(k, blocks=8):
    v = [float(r[k]) for r in rows]
    b = [sum(v[i * len(v) // blocks:(i + 1) * len(v) // blocks]) / max(1, (i + 1) * len(v) // blocks - i * len(v) // blocks) for i in range(blocks)]
    m = sum(b) / blocks
    return f"{sum(v) / len(v):.5f},{(sum((x - m) ** 2 for x in b) / (blocks - 1) / blocks) ** 0.5:.5f}"
tau = s["steps"] * dt
print(f"{s['steps']},{s['wall_seconds']:.2f},{s['wall_seconds'] / tau:.4f},{stats('kT_fluid')},{stats('kT_colloid')}")
PY
}
# `failure_reason RUN`: the last error line of a failed run's log.
failure_reason() {
  local log="$1.log"
  { grep '^error' "$log" 2>/dev/null || tail -1 "$log" 2>/dev/null || echo "no summary"; } | tail -1 | tr ',"' ";'"
}

if [ "$system" = equilibrium ]; then
  out=${1:-data/timestep}
  time=${2:-100}
  export THERMO_PER_TAU=10  # the temperatures' statistics: ten rows per τ (the colloids' kT decorrelates in ≈ 0.3 τ)
  base=pipelines/scenes/suspension-equilibrium.toml
  mkdir -p "$out/runs/equilibrium" "$out/scenes"
  start="$out/runs/equilibrium/start"
  s="$out/scenes/equilibrium-velocity-verlet.toml"
  scene_with "$base" velocity-verlet "$s"
  simulate_once "$start" "$s" 0.005 4000 --set 'species.1.volume_fraction=0.6'
  [ -f "$start/checkpoint.bin" ] || { echo "timestep: the equilibrium start failed ($start.log)" >&2; exit 1; }
  plan=(
    "velocity-verlet|0.0025 0.005 0.01 0.0125 0.015"
    "groot-warren-0.65|0.005 0.01"
    "shardlow|0.005 0.01 0.02 0.03 0.04 0.05"
    "shardlow-sub4|0.01 0.02 0.03 0.04 0.05"
    "shardlow-sub8|0.03 0.05"
    "shardlow-baoab|0.01 0.02 0.03 0.04 0.05"
  )
  csv="$out/equilibrium.csv"
  echo "integrator,dt,status,reason,steps,wall_seconds,cpu_seconds_per_tau,kt_fluid,kt_fluid_err,kt_colloid,kt_colloid_err" > "$csv"
  for entry in "${plan[@]}"; do
    IFS='|' read -r name dts <<<"$entry"
    s="$out/scenes/equilibrium-$name.toml"
    scene_with "$base" "$name" "$s"
    for dt in $dts; do
      run="$out/runs/equilibrium/$name-dt$dt"
      simulate_once "$run" "$s" "$dt" "$(python3 -c "print(round($time / $dt))")" \
        --initial "$start/checkpoint.bin" --set 'species.1.volume_fraction=0.6' --set "output.sample_interval=1"
      if [ -f "$run/summary.json" ]; then
        echo "$name,$dt,ok,,$(kt_columns "$run" "$dt")" >> "$csv"
      else
        echo "$name,$dt,failed,$(failure_reason "$run"),,,,,,," >> "$csv"
      fi
    done
  done
  echo "timestep: wrote $csv" >&2
  exit 0
fi

[ "$system" = suspension ] || { echo "timestep: unknown system $system (fluid, suspension or equilibrium)" >&2; exit 1; }
start=${1:-data/pipelines/sensitivity/runs/paper-planar-p60-f120/checkpoint.bin}
out=${2:-data/timestep}
time=${3:-200}
scene=${SCENE:-data/pipelines/sensitivity/scenes/paper-planar-p60-f120.toml}
args=${ARGS:-data/paper-scale/settings/channel.args}
[ -f "$start" ] || { echo "timestep: no start checkpoint $start" >&2; exit 1; }
mkdir -p "$out/runs" "$out/analysis" "$out/scenes"

plan=(
  "velocity-verlet|0.001 0.0025 0.005 0.0075 0.01 0.0125 0.015"
  "groot-warren-0.65|0.005 0.01"
  "shardlow|0.005 0.01 0.015 0.02 0.03 0.04"
)
for entry in "${plan[@]}"; do
  IFS='|' read -r name dts <<<"$entry"
  s="$out/scenes/$name.toml"
  scene_with "$scene" "$name" "$s"
  for dt in $dts; do
    simulate_once "$out/runs/$name-dt$dt" "$s" "$dt" "$(python3 -c "print(round($time / $dt))")" \
      --initial "$start" --set "output.stress_samples=1"
  done
done

csv="$out/suspension.csv"
echo "integrator,dt,status,reason,steps,wall_seconds,cpu_seconds_per_tau,plug_velocity,plug_velocity_err,thickness_over_sigma,thickness_over_sigma_err,kt_fluid,kt_fluid_err,kt_colloid,kt_colloid_err" > "$csv"
for entry in "${plan[@]}"; do
  IFS='|' read -r name dts <<<"$entry"
  for dt in $dts; do
    run="$out/runs/$name-dt$dt"
    an="$out/analysis/$name-dt$dt"
    if [ -f "$run/summary.json" ] && { [ -f "$an/channel.json" ] || { mkdir -p "$an" && "$bin" analyze channel "$run" $(cat "$args") --out "$an" 2> "$an.log"; }; }; then
      status=ok
    else
      status=failed
    fi
    python3 - "$run" "$an" "$name" "$dt" "$status" >> "$csv" <<'PY'
import csv, json, os, sys
run, an, name, dt, status = sys.argv[1:]
row = [name, dt, status]
if status == "failed":
    log = open(run + ".log").read().strip().splitlines() if os.path.exists(run + ".log") else []
    reason = next((l for l in reversed(log) if l.startswith("error")), log[-1] if log else "no summary")
    print(",".join(row + [reason.replace(",", ";").replace('"', "'")] + [""] * 11))
    sys.exit()
s = json.load(open(f"{run}/summary.json"))
c = json.load(open(f"{an}/channel.json"))
rows = list(csv.DictReader(open(f"{run}/thermo.csv")))[1:]
rows = rows[len(rows) // 10:]
mean = lambda k: sum(float(r[k]) for r in rows) / len(rows)
def block_err(k, blocks=8):
    v = [float(r[k]) for r in rows]
    b = [sum(v[i * len(v) // blocks:(i + 1) * len(v) // blocks]) / max(1, (i + 1) * len(v) // blocks - i * len(v) // blocks) for i in range(blocks)]
    m = sum(b) / blocks
    return (sum((x - m) ** 2 for x in b) / (blocks - 1) / blocks) ** 0.5
plug = c.get("plug") or {}
layer = c.get("layer") or {}
steps = s["steps"]
tau = steps * float(dt)
print(",".join(row + ["", str(steps), f"{s['wall_seconds']:.2f}", f"{s['wall_seconds'] / tau:.4f}",
                      str(plug.get("velocity", "")), str(plug.get("velocity_err", "")),
                      str(layer.get("thickness_over_sigma", "")),
                      str(layer.get("thickness_err", 0) / 2.5 if layer else ""),
                      f"{mean('kT_fluid'):.5f}", f"{block_err('kT_fluid'):.5f}",
                      f"{mean('kT_colloid'):.5f}", f"{block_err('kT_colloid'):.5f}"]))
PY
  done
done
echo "timestep: wrote $csv" >&2
