#!/usr/bin/env bash
# `make bench`, engine against an earlier commit: the φ = 0.60 suspension (suspension-60.toml at rest, Δt = 0.005,
# recording off) and the standard fluid, run by this tree's binary and by the binary of commit REV (default
# 17edb26, the commit before issue 17's work), in alternation (A B A B, the order flipped every round) so that
# drifts in the machine's speed hit both. Both start from one checkpoint of the developed suspension, so the
# packing's set-up is not timed. Reports particle-steps per second per run, the medians, the ratio, and whether
# the two binaries computed the same trajectory (state SHA-256: they do not since the 32-bit noise hash of
# 2026-12-18 changed every trajectory, so each binary's list builds per run are printed too, to show that both did
# the same work); writes reports/bench/against-commit.json
# (against-commit-side.json under MODE=side).
#
# The old binary is built once from a git worktree into target/bench/plugflow-REV, sharing this tree's target
# directory so that the dependencies are not compiled again (the same Cargo.lock; about 2 minutes); this tree's
# workspace crates are rebuilt after it, as the old build replaces them.
#
# MODE=side (one thread only) runs the two binaries at the same time instead, each pinned to its own CPU
# (`taskset`), the CPUs swapped every round: both then see the same state of a shared, drifting host, and the
# per-round ratio is stable to about ±2 % where alternating runs scatter by ±20 %. The price is that each run
# shares the last-level cache and the memory bus with the other, which alternating runs do not: the ratio is then
# that of two loaded runs, not of one run alone. Needs two CPUs.
# Usage: pipelines/bench/against-commit.sh [ROUNDS=4] [STEPS=1500] [THREADS=1] [REV=17edb26] [MODE=alternate|side]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-4}; steps=${2:-1500}; threads=${3:-1}; rev=${4:-17edb26}; mode=${5:-alternate}
case "$mode" in
  alternate) ;;
  side)
    if [ "$threads" != 1 ]; then echo "MODE=side runs one thread per binary (THREADS=1), not $threads" >&2; exit 2; fi
    if [ "$(nproc)" -lt 2 ]; then echo "MODE=side needs two CPUs; this machine has $(nproc)" >&2; exit 2; fi ;;
  *) echo "MODE must be alternate or side, not '$mode'" >&2; exit 2 ;;
esac
new=target/release/plugflow
old=target/bench/plugflow-$rev
out=reports/bench; mkdir -p "$out" target/bench
if [ ! -x "$old" ]; then
  # The worktree lies outside this tree: cargo merges the .cargo/config.toml of every directory above the build,
  # and a second copy of the rustflags would change every dependency's hash (a full rebuild).
  wt=$(mktemp -d)/plugflow-$rev
  git worktree add --detach "$wt" "$rev" >/dev/null
  (cd "$wt" && CARGO_TARGET_DIR="$OLDPWD/target" cargo build --release --locked --bin plugflow)
  cp "$new" "$old"
  git worktree remove --force "$wt"
  # The old build wrote its workspace crates under the same names as this tree's, with fingerprints newer than
  # this tree's sources: touch them, or cargo would take the old artifacts for fresh.
  find crates -name '*.rs' -exec touch {} +
  cargo build --release --locked --bin plugflow
fi
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
off=(--set output.frame_interval=1000000000 --set output.checkpoint_interval=1000000000)
rest=(--set "body_force.force=[0.0, 0.0, 0.0]" --set run.dt=0.005)
# The start: 1000 steps of the suspension at rest, by this tree's binary (both read the same checkpoint format).
"$new" simulate pipelines/scenes/suspension-60.toml --out "$work/start" --threads 2 --steps 1000 --quiet \
  --set output.frame_interval=1000000000 --set output.checkpoint_interval=1000 "${rest[@]}"
rows="$work/rows"
# One run of SCENE by BIN into DIR (on CPU CPU, under MODE=side).
run() {
  local bin=$1 scene=$2 d=$3 cpu=${4:-}
  local pin=(); [ -n "$cpu" ] && pin=(taskset -c "$cpu")
  rm -rf "$d"
  if [ "$scene" = suspension-60 ]; then
    "${pin[@]}" "$bin" simulate pipelines/scenes/suspension-60.toml --initial "$work/start/checkpoint.bin" --out "$d" \
      --threads "$threads" --steps "$steps" --quiet "${off[@]}" "${rest[@]}"
  else
    "${pin[@]}" "$bin" simulate pipelines/scenes/fluid.toml --out "$d" --threads "$threads" --steps "$steps" --quiet "${off[@]}"
  fi
}
# Appends the row of the run in DIR (round R, binary LABEL, scene SCENE).
record() {
  python3 -c "
import json; s = json.load(open('$1/summary.json'))
print(json.dumps({'round': $2, 'binary': '$3', 'scene': '$4', 'mode': '$mode', 'particles': s['particles'], 'steps': s['steps'],
  'particle_steps_per_second': s['particle_steps_per_second'], 'phase_seconds': s['phase_seconds'],
  'neighbor_builds': s['neighbor_builds'], 'state_sha256': s['state_sha256']}))" >>"$rows"
}
for r in $(seq 1 "$rounds"); do
  if [ "$mode" = side ]; then
    # The new binary on CPU 0 in odd rounds, on CPU 1 in even ones.
    cpu_new=$(( (r + 1) % 2 )); cpu_old=$(( r % 2 ))
    for scene in suspension-60 fluid; do
      run "$new" "$scene" "$work/run-new" "$cpu_new" & a=$!
      run "$old" "$scene" "$work/run-old" "$cpu_old" & b=$!
      wait "$a"; wait "$b"
      record "$work/run-new" "$r" new "$scene"
      record "$work/run-old" "$r" "$rev" "$scene"
    done
    continue
  fi
  if [ $((r % 2)) = 1 ]; then order=("$new" "$old"); else order=("$old" "$new"); fi
  for bin in "${order[@]}"; do
    for scene in suspension-60 fluid; do
      run "$bin" "$scene" "$work/run"
      record "$work/run" "$r" "$([ "$bin" = "$new" ] && echo new || echo "$rev")" "$scene"
    done
  done
done
report=$out/against-commit.json
if [ "$mode" = side ]; then report=$out/against-commit-side.json; fi
python3 - "$rows" "$report" "$rev" "$threads" "$mode" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
rev, threads, mode = sys.argv[3], int(sys.argv[4]), sys.argv[5]
res = {"old": rev, "threads": threads, "mode": mode, "rows": rows}
def runs(scene, binary):
    return [r for r in rows if r["scene"] == scene and r["binary"] == binary]
for scene in ("suspension-60", "fluid"):
    rate = {b: [r["particle_steps_per_second"] for r in runs(scene, b)] for b in ("new", rev)}
    med = {b: statistics.median(v) for b, v in rate.items()}
    per_round = [n / o for n, o in zip(rate["new"], rate[rev])]
    same = len({r["state_sha256"] for r in rows if r["scene"] == scene}) == 1
    builds = {b: statistics.median(r["neighbor_builds"] for r in runs(scene, b)) for b in ("new", rev)}
    res[scene] = {"median_new": med["new"], "median_old": med[rev], "ratio": med["new"] / med[rev],
                  "ratio_per_round": per_round, "same_trajectory": same, "builds": builds}
    print(f"{scene}, {threads} thread(s), {mode}: new {med['new'] / 1e6:.2f} M particle-steps/s, {rev} {med[rev] / 1e6:.2f} M: "
          f"{med['new'] / med[rev]:.2f}x (rounds " + ", ".join(f"{x:.2f}" for x in per_round) + "); "
          + ("the same trajectory" if same else "different trajectories")
          + f"; list builds {builds['new']:g} (new), {builds[rev]:g} ({rev})")
json.dump(res, open(sys.argv[2], "w"), indent=1)
PY
echo "wrote $report"
