#!/usr/bin/env bash
# `make bench`, engine against an earlier commit: the φ = 0.60 suspension (suspension-60.toml at rest, Δt = 0.005,
# recording off) and the standard fluid, run by this tree's binary and by the binary of commit REV (default
# 17edb26, the commit before issue 17's work), in alternation (A B A B, the order flipped every round) so that
# drifts in the machine's speed hit both. Both start from one checkpoint of the developed suspension, so the
# packing's set-up is not timed. Reports particle-steps per second per run, the medians, the ratio, and whether
# the two binaries computed the same trajectory (state SHA-256); writes reports/bench/against-commit.json.
#
# The old binary is built once from a git worktree into target/bench/plugflow-REV, sharing this tree's target
# directory so that the dependencies are not compiled again (the same Cargo.lock; about 2 minutes); this tree's
# workspace crates are rebuilt after it, as the old build replaces them.
# Usage: pipelines/bench/against-commit.sh [ROUNDS=4] [STEPS=1500] [THREADS=1] [REV=17edb26]
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${1:-4}; steps=${2:-1500}; threads=${3:-1}; rev=${4:-17edb26}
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
for r in $(seq 1 "$rounds"); do
  if [ $((r % 2)) = 1 ]; then order=("$new" "$old"); else order=("$old" "$new"); fi
  for bin in "${order[@]}"; do
    for scene in suspension-60 fluid; do
      d="$work/run"; rm -rf "$d"
      if [ "$scene" = suspension-60 ]; then
        "$bin" simulate pipelines/scenes/suspension-60.toml --initial "$work/start/checkpoint.bin" --out "$d" \
          --threads "$threads" --steps "$steps" --quiet "${off[@]}" "${rest[@]}"
      else
        "$bin" simulate pipelines/scenes/fluid.toml --out "$d" --threads "$threads" --steps "$steps" --quiet "${off[@]}"
      fi
      label=$([ "$bin" = "$new" ] && echo new || echo "$rev")
      python3 -c "
import json; s = json.load(open('$d/summary.json'))
print(json.dumps({'round': $r, 'binary': '$label', 'scene': '$scene', 'particles': s['particles'], 'steps': s['steps'],
  'particle_steps_per_second': s['particle_steps_per_second'], 'phase_seconds': s['phase_seconds'],
  'state_sha256': s['state_sha256']}))" >>"$rows"
    done
  done
done
python3 - "$rows" "$out/against-commit.json" "$rev" "$threads" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
rev, threads = sys.argv[3], int(sys.argv[4])
res = {"old": rev, "threads": threads, "rows": rows}
for scene in ("suspension-60", "fluid"):
    rate = {b: [r["particle_steps_per_second"] for r in rows if r["scene"] == scene and r["binary"] == b]
            for b in ("new", rev)}
    med = {b: statistics.median(v) for b, v in rate.items()}
    per_round = [n / o for n, o in zip(rate["new"], rate[rev])]
    same = len({r["state_sha256"] for r in rows if r["scene"] == scene}) == 1
    res[scene] = {"median_new": med["new"], "median_old": med[rev], "ratio": med["new"] / med[rev],
                  "ratio_per_round": per_round, "same_trajectory": same}
    print(f"{scene}, {threads} thread(s): new {med['new'] / 1e6:.2f} M particle-steps/s, {rev} {med[rev] / 1e6:.2f} M: "
          f"{med['new'] / med[rev]:.2f}x (rounds " + ", ".join(f"{x:.2f}" for x in per_round) + "); "
          + ("the same trajectory" if same else "DIFFERENT trajectories"))
json.dump(res, open(sys.argv[2], "w"), indent=1)
PY
echo "wrote $out/against-commit.json"
