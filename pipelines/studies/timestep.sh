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
# `timestep.sh suspension [OUT=data/timestep] [STARTS=6] [WINDOW=40]`: the paper's φ = 0.60 planar flow at
# F_D = 0.12 (SCENE, default the paper-scale run's scene), developed once by BAOAB at Δt = 0.03 for 1 000 τ, then
# STARTS states 100 τ apart; from each, every integrator and Δt runs WINDOW τ (LANES runs side by side), analysed
# like the paper-scale runs from the end of the window's first quarter (`analyze channel`, and `analyze steady`
# for the central-band velocity). One row per integrator and Δt in OUT/suspension.csv: the mean over the starts
# of each quantity and of its paired difference to the reference run (velocity Verlet at Δt = 0.0025) from the
# same start, relative, with standard errors over the starts: plug velocity, central-band velocity, layer
# thickness b/σ_c, fluid and colloid kT (peculiar, ten thermo rows per τ); CPU seconds per τ (user + system) and
# the engine's seconds per τ by phase.
#
# `timestep.sh equilibrium [OUT=data/timestep] [TIME=100]`: the paper's suspension in equilibrium (the interactions
# of pipelines/scenes/suspension-equilibrium.toml at φ = 0.60 in a periodic 15³ box: 248 colloids, 4 038 solvent
# particles; no walls, no flow), from one state equilibrated 20 τ by velocity Verlet at Δt = 0.005, for TIME τ at
# each integrator and Δt (shardlow-subN: the splitting with N colloid substeps); both species must hold kT = 1,
# so each row's kT − 1 is the time step's error alone. One row per run in OUT/equilibrium.csv: integrator, dt,
# status, reason, steps, wall seconds, CPU seconds per τ, fluid and colloid kT (thermo rows after the first tenth,
# eight-block errors).
# `timestep.sh cost [OUT=data/timestep] [TIME=10]`: the suspension's integrators timed side by side (ROUNDS
# rounds, two runs at a time from the study's first start): OUT/cost.csv, CPU seconds per τ and by phase.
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
    shardlow-baoab*)
      # shardlow-baoab[-ou][-lubN][-wsN]: the BAOAB order with its wall options (docs/model.md).
      printf 'kind = "shardlow"\norder = "baoab"'
      local option
      for option in $(tr '-' ' ' <<<"${1#shardlow-baoab}"); do
        case $option in
          ou) printf '\nexact_wall_drift = true' ;;
          lub*) printf '\nlubrication_sweeps = %s' "${option#lub}" ;;
          ws*) printf '\nwall_substeps = %s' "${option#ws}" ;;
          *) echo "timestep: unknown BAOAB option $option in $1" >&2; exit 1 ;;
        esac
      done ;;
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
  # CPU seconds (user + system) beside the wall time: runs side by side share the cores, which stretches wall
  # time, not CPU time.
  /usr/bin/time -o "$run.time" -f '%U %S' "$bin" simulate "$scene" --out "$run" --threads "${THREADS:-1}" --quiet "$@" \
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
    "shardlow-baoab-lub4|0.03 0.05"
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

if [ "$system" = cost ]; then
  # The CPU cost per τ of the suspension's integrators, timed side by side: the CPU seconds of the suspension
  # study's rows come from runs days apart on a shared machine, whose speed changes by ±20 %; these come from
  # ROUNDS rounds in which every integrator runs TIME τ from the study's first start, two at a time (one thread
  # each), in a rotated order per round. One row per integrator and Δt in OUT/cost.csv: CPU seconds per τ (user
  # + system; mean and spread over the rounds) and the engine's seconds per τ by phase.
  out=${1:-data/timestep}
  time=${2:-10}
  rounds=${ROUNDS:-3}
  runs="$out/runs/cost"
  start="$out/runs/suspension/start-1/checkpoint.bin"
  [ -f "$start" ] || { echo "timestep: no $start (run timestep.sh suspension first)" >&2; exit 1; }
  plan=(${COST_PLAN:-velocity-verlet:0.0025 velocity-verlet:0.005 velocity-verlet:0.0125 shardlow-baoab:0.03 shardlow-baoab-ou-lub4-ws3:0.03 shardlow-baoab-ou-lub4-ws5:0.05})
  for r in $(seq 1 "$rounds"); do
    mkdir -p "$runs/$r"
    n=${#plan[@]}
    for j in $(seq 0 $((n - 1))); do
      entry=${plan[$(((j + r) % n))]}
      name=${entry%%:*}; dt=${entry#*:}
      [ -f "$out/scenes/suspension-$name.toml" ] || { echo "timestep: no scene for $name (run timestep.sh suspension)" >&2; exit 1; }
      while [ "$(jobs -rp | wc -l)" -ge 2 ]; do wait -n || true; done
      simulate_once "$runs/$r/$name-dt$dt" "$out/scenes/suspension-$name.toml" "$dt" \
        "$(python3 -c "print(round($time / $dt))")" --initial "$start" --set output.stress_samples=1 &
    done
    wait
  done
  python3 - "$runs" "$out/cost.csv" "$rounds" "${plan[@]}" <<'PY'
import csv, json, sys
runs, table, rounds, plan = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4:]
phases = ["pair_forces", "gather", "neighbor", "friction", "integrate", "walls", "body_force"]
out = []
for entry in plan:
    name, dt = entry.split(":")
    cpu, ph = [], {p: 0.0 for p in phases}
    for r in range(1, rounds + 1):
        run = f"{runs}/{r}/{name}-dt{dt}"
        s = json.load(open(f"{run}/summary.json"))
        tau = s["steps"] * float(s["dt"])
        cpu.append(sum(map(float, open(run + ".time").read().split()[-2:])) / tau)
        for p in phases:
            ph[p] += s.get("phase_seconds", {}).get(p, 0.0) / tau / rounds
    m = sum(cpu) / len(cpu)
    out.append({"integrator": name, "dt": dt, "rounds": rounds, "cpu_seconds_per_tau": m,
                "cpu_min": min(cpu), "cpu_max": max(cpu)} | {f"seconds_{p}": ph[p] for p in phases})
with open(table, "w", newline="") as fh:
    w = csv.DictWriter(fh, list(out[0])); w.writeheader(); w.writerows(out)
print(f"timestep: wrote {table}", file=sys.stderr)
PY
  exit 0
fi
[ "$system" = suspension ] || { echo "timestep: unknown system $system (fluid, suspension, equilibrium or cost)" >&2; exit 1; }
# The suspension's plug velocity wanders by ±10 % over hundreds of τ (the plug's structure and position change
# slowly: data/timestep/long), so one window per Δt cannot resolve a 2 % time-step error. Paired windows can: from
# each of STARTS states of one developed flow, every integrator and Δt runs the same WINDOW τ, and the difference
# to the reference run from the same state leaves the slow wander out (it is common to both for tens of τ).
out=${1:-data/timestep}
starts=${2:-6}
window=${3:-40}
lanes=${LANES:-1}            # runs side by side (one thread each)
scene=${SCENE:-data/paper-scale/scenes/paper-planar-p60-f120.toml}
export THERMO_PER_TAU=10
relax=$(python3 -c "print($window / 4)")   # the first quarter of each window is the change of integrator settling
runs="$out/runs/suspension"
mkdir -p "$runs" "$out/scenes"
plan=(
  "velocity-verlet|0.0025 0.005 0.01 0.0125"
  "shardlow|0.01 0.03"
  "shardlow-sub4|0.03"
  "shardlow-baoab|0.01 0.02 0.03 0.04 0.05"
  "shardlow-baoab-ou|0.02 0.03 0.04 0.05"
  "shardlow-baoab-lub4|0.02 0.03 0.04 0.05"
  "shardlow-baoab-lub8|0.03 0.05"
  "shardlow-baoab-ou-lub4|0.02 0.03 0.05"
  "shardlow-baoab-ou-ws12|0.03"
  "shardlow-baoab-ou-lub4-ws3|0.03|${DEEP_STARTS:-24}"
  "shardlow-baoab-ou-lub4-ws4|0.04|${DEEP_STARTS:-24}"
  "shardlow-baoab-ou-lub4-ws5|0.05|${DEEP_STARTS:-24}"
)
# An entry's third field: its own number of starts (the candidate for the issue's 1 % needs more than STARTS to
# resolve it); the reference runs from as many starts as any entry asks for.
most=$starts
for entry in "${plan[@]}"; do
  IFS='|' read -r _ _ n <<<"$entry"; [ "${n:-$starts}" -gt "$most" ] && most=$n
done
reference="velocity-verlet-dt0.0025"
for entry in "${plan[@]}"; do
  IFS='|' read -r name _ <<<"$entry"; scene_with "$scene" "$name" "$out/scenes/suspension-$name.toml"
done
# The flow developed once (1 000 τ by BAOAB at Δt = 0.03 from the packing), then a chain of 100 τ segments whose
# end states are the windows' starts.
dev=$out/scenes/suspension-shardlow-baoab.toml
chain=(--set output.frame_interval=333 --set output.thermo_interval=33 --set output.checkpoint_interval=3333
       --set output.stress_samples=1)
simulate_once "$runs/develop" "$dev" 0.03 33333 "${chain[@]}"
for k in $(seq 1 "$most"); do
  prev=$runs/develop; [ "$k" -gt 1 ] && prev=$runs/start-$((k - 1))
  [ -f "$prev/checkpoint.bin" ] || { echo "timestep: no state $prev/checkpoint.bin ($prev.log)" >&2; exit 1; }
  # Two threads: the chain is sequential, and its states are the same bits on any thread count.
  THREADS=2 simulate_once "$runs/start-$k" "$dev" 0.03 3333 --initial "$prev/checkpoint.bin" "${chain[@]}"
done
# `arm K NAME DT`: the window from start K, analysed like the paper-scale runs from the end of its first quarter.
arm() {
  local k=$1 name=$2 dt=$3 run="$runs/$1/$2-dt$3"
  mkdir -p "$runs/$k"
  simulate_once "$run" "$out/scenes/suspension-$name.toml" "$dt" "$(python3 -c "print(round($window / $dt))")" \
    --initial "$runs/start-$k/checkpoint.bin" --set output.stress_samples=1
  if [ -f "$run/summary.json" ] && [ ! -f "$run/analysis/channel.json" ]; then
    "$bin" analyze channel "$run" --width 2.5 --offset 0 --kinetic lab --blocks 10 --factor 0.95 \
      --plug-tolerance 0.05 --min-plug-fraction 0.25 --criterion velocity --shear-rate-fraction 0.1 \
      --from "$relax" --out "$run/analysis" 2>> "$run.log" || true
  fi
  # The central-band velocity per frame (the steady series), the plug's other measure.
  if [ -f "$run/summary.json" ] && [ ! -f "$run/steady/series.csv" ]; then
    "$bin" analyze steady "$run" --out "$run/steady" > /dev/null 2>> "$run.log" || true
  fi
  # The species' temperature profiles in the thermo's slabs of 0.25 (frames: end-of-step velocities), for the
  # colloids' temperature away from the walls and in the layer at them.
  if [ -f "$run/summary.json" ] && [ ! -f "$run/bins/bins.csv" ]; then
    "$bin" analyze bins "$run" --width 0.25 --from "$relax" --out "$run/bins" > /dev/null 2>> "$run.log" || true
  fi
}
# The reference first, then the integrators named in FIRST (space-separated), then the rest: each integrator and
# Δt from every start before the next, so that a study stopped early has whole rows.
pairs=("velocity-verlet 0.0025 $most")
for pass in first rest; do
  for entry in "${plan[@]}"; do
    IFS='|' read -r name dts n <<<"$entry"
    case " ${FIRST:-} " in *" $name "*) [ $pass = first ] || continue ;; *) [ $pass = rest ] || continue ;; esac
    for dt in $dts; do [ "$name-dt$dt" = "$reference" ] || pairs+=("$name $dt ${n:-$starts}"); done
  done
done
jobs_list=()
for pair in "${pairs[@]}"; do
  read -r name dt n <<<"$pair"
  for k in $(seq 1 "$n"); do jobs_list+=("$k $name $dt"); done
done
for job in "${jobs_list[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$lanes" ]; do wait -n || true; done
  arm $job &
done
wait
python3 - "$runs" "$out/suspension.csv" "$starts" "$relax" "$reference" "${plan[@]}" <<'PY'
import csv, json, math, os, sys
runs, table, starts, relax, reference, plan = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), sys.argv[5], sys.argv[6:]
window = 4 * relax
def arm(k, name):
    """One window's numbers (None when it failed), and the error line of a failed one."""
    run = f"{runs}/{k}/{name}"
    if not all(os.path.exists(f"{run}/{f}") for f in ("analysis/channel.json", "steady/series.csv", "bins/bins.csv")):
        log = open(run + ".log").read().strip().splitlines() if os.path.exists(run + ".log") else []
        return None, next((l for l in reversed(log) if l.startswith("error")), log[-1] if log else "no summary")
    s = json.load(open(f"{run}/summary.json")); c = json.load(open(f"{run}/analysis/channel.json"))
    rows = [r for r in csv.DictReader(open(f"{run}/thermo.csv")) if float(r["time"]) >= relax]
    series = [r for r in csv.DictReader(open(f"{run}/steady/series.csv")) if float(r["time"]) >= relax]
    mean = lambda rs, key: sum(float(r[key]) for r in rs) / len(rs)
    dt = float(s["dt"])
    every = list(csv.DictReader(open(f"{run}/thermo.csv")))
    span = float(every[-1]["time"]) - float(every[0]["time"])
    bounces = lambda k: (float(every[-1][f"bounce_{k}"]) - float(every[0][f"bounce_{k}"])) / span
    # The colloids' temperature from the frames' slabs, weighted by their count: in the core (slabs ≥ 12 r_c from
    # the surfaces), in the layers within 5 r_c of them, and over the whole channel (whose ratio to the thermo's
    # half-step kT_colloid is the frames' end-of-step bias).
    surfaces = (1.0, 51.0)  # the paper-scale scene's planar surfaces (t_w = 1, L_y = 52)
    slabs = [(float(b["y"]), float(b["n_colloid"]), float(b["kT_colloid"]), float(b["kT_fluid"]))
             for b in csv.DictReader(open(f"{run}/bins/bins.csv"))]
    def slab_kt(keep, k=2):
        w = [(sl[1], sl[k]) for sl in slabs if keep(min(sl[0] - surfaces[0], surfaces[1] - sl[0])) and math.isfinite(sl[k]) and sl[1] > 0]
        return sum(n * t for n, t in w) / sum(n for n, _ in w) if w else math.nan
    return {"plug": (c.get("plug") or {}).get("velocity", math.nan),
            "kt_colloid_core": slab_kt(lambda d: d >= 12.0), "kt_colloid_layer": slab_kt(lambda d: d < 5.0),
            "kt_colloid_frames": slab_kt(lambda d: True), "kt_fluid_core": slab_kt(lambda d: d >= 12.0, 3),
            "colloid_bounces": bounces("colloid"), "fluid_bounces": bounces("fluid"),
            "band": mean(series, "plug_velocity"),
            "thickness": (c.get("layer") or {}).get("thickness_over_sigma", math.nan),
            "kt_fluid": mean(rows, "kT_fluid"), "kt_colloid": mean(rows, "kT_colloid"),
            "cpu": sum(map(float, open(run + ".time").read().split()[-2:])) / (s["steps"] * dt),
            "phases": {p: t / (s["steps"] * dt) for p, t in s.get("phase_seconds", {}).items()}}, ""
def stat(v):
    """Mean and standard error over the starts."""
    v = [x for x in v if math.isfinite(x)]
    if not v:
        return math.nan, math.nan
    m = sum(v) / len(v)
    return m, (sum((x - m) ** 2 for x in v) / (len(v) - 1) / len(v)) ** 0.5 if len(v) > 1 else math.nan
keys = ["plug", "band", "thickness", "kt_fluid", "kt_colloid", "kt_colloid_core", "kt_colloid_layer",
        "kt_colloid_frames", "kt_fluid_core"]
phases = ["pair_forces", "gather", "neighbor", "friction", "integrate", "walls", "body_force"]
out = []
for entry in plan:
    name, dts, *own = entry.split("|")
    for dt in dts.split():
        row = {"integrator": name, "dt": dt, "window": window}
        arms, reasons = [], []
        for k in range(1, (int(own[0]) if own and own[0] else starts) + 1):
            a, why = arm(k, f"{name}-dt{dt}")
            ref, _ = arm(k, reference)
            if a is None:
                reasons.append(why)
            elif ref is not None:
                arms.append((a, ref))
        if reasons or not arms:
            row |= {"status": "failed", "reason": (reasons or ["no reference"])[0].replace(",", ";").replace('"', "'"),
                    "starts": len(arms)}
            out.append(row); continue
        row |= {"status": "ok", "reason": "", "starts": len(arms)}
        row["cpu_seconds_per_tau"] = sum(a["cpu"] for a, _ in arms) / len(arms)
        # Bounce-backs per τ at the walls (the whole window), which grow with Δt where particles overshoot.
        for k in ("colloid", "fluid"):
            row[f"{k}_bounces_per_tau"] = sum(a[f"{k}_bounces"] for a, _ in arms) / len(arms)
        for p in phases:
            row[f"cpu_{p}"] = sum(a["phases"].get(p, 0.0) for a, _ in arms) / len(arms)
        for key in keys:
            row[key], row[f"{key}_err"] = stat([a[key] for a, _ in arms])
            # The paired difference, relative to the reference's mean over the same starts.
            d, e = stat([a[key] - r[key] for a, r in arms])
            scale = stat([r[key] for _, r in arms])[0]
            row[f"{key}_diff"], row[f"{key}_diff_err"] = d / scale, e / scale
        out.append(row)
cols = ["integrator", "dt", "status", "reason", "window", "starts", "cpu_seconds_per_tau"] + [f"cpu_{p}" for p in phases]
cols += ["colloid_bounces_per_tau", "fluid_bounces_per_tau"]
for key in keys:
    cols += [key, f"{key}_err", f"{key}_diff", f"{key}_diff_err"]
with open(table, "w", newline="") as fh:
    w = csv.DictWriter(fh, cols); w.writeheader(); w.writerows(out)
print(f"timestep: wrote {table}", file=sys.stderr)
PY
