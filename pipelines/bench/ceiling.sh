#!/usr/bin/env bash
# `make bench`, ceiling part (issue 17): how far the pair loop is from the machine's limits. Measures the machine's
# memory bandwidth (STREAM copy and triad) and peak double-precision arithmetic (AVX2 FMA chains) with
# crates/forces/examples/ceiling.rs, then runs the standard fluid (21 600 particles, Δt = 0.01, recording off) on
# one and two threads and divides what the pair phases move and compute per pair slot by the time they take:
#
#   pair forces (geometry pass + DPD evaluation): 45 flops per slot, counted in crates/forces/src/pairwise.rs
#     (geometry 14: separation with its image shift, relative velocity, r·v; evaluation 25: r², √, 1/r, θ scaled,
#     the DPD weight and the three parts, the force components, the virial) and ≈ 50 bytes per slot from beyond the
#     core's caches (the slot's row, neighbour and image code 9 B streamed in, force and virial 32 B streamed out,
#     the per-step packed copy of the particles ≈ 9 B per slot; the 64-byte records of the neighbours are reused from
#     cache, the chunk's geometry scratch stays in L2);
#   gather: 6 flops per slot, ≈ 52 bytes per slot (the row's forces 24 B streamed, the transposed index 4 B, and the
#     incoming slots' forces 24 B at scattered addresses).
#
# The byte counts are a model of the loop's minimal traffic (no hardware counters on these virtual machines), so
# the fractions are lower bounds on what the loop asks of memory. Writes reports/bench/ceiling.json.
# Usage: pipelines/bench/ceiling.sh [STEPS=1500]
set -euo pipefail
cd "$(dirname "$0")/../.."
steps=${1:-1500}
bin=${PLUGFLOW_BIN:-target/release/plugflow}
out=reports/bench; mkdir -p "$out"
cargo build --release --locked -q -p plugflow-forces --example ceiling
machine=$(target/release/examples/ceiling)
rows=$(mktemp)
off=(--set output.frame_interval=1000000000 --set output.checkpoint_interval=1000000000)
for t in 1 2; do
  d=$(mktemp -d)
  "$bin" simulate pipelines/scenes/fluid.toml --out "$d" --threads "$t" --steps "$steps" --quiet "${off[@]}"
  python3 -c "
import json; s = json.load(open('$d/summary.json'))
print(json.dumps({'threads': $t, 'particles': s['particles'], 'steps': s['steps'],
  'pairs_per_particle': s['neighbor_pairs_per_particle'], 'phase_seconds': s['phase_seconds'],
  'particle_steps_per_second': s['equilibrated_particle_steps_per_second']}))" >>"$rows"
  rm -rf "$d"
done
python3 - "$rows" "$out/ceiling.json" "$machine" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
machine = json.loads(sys.argv[3])
model = {"pair_forces": {"flops": 45, "bytes": 50}, "gather": {"flops": 6, "bytes": 52}}
res = {"machine": machine, "model_per_slot": model, "rows": []}
print("machine: " + "; ".join(f"{m['threads']} thread(s): copy {m['copy_gb_per_s']:.1f} GB/s, triad "
      f"{m['triad_gb_per_s']:.1f} GB/s, FMA {m['fma_gflop_per_s']:.1f} GFLOP/s" for m in machine["threads"]))
for r in rows:
    m = next((m for m in machine["threads"] if m["threads"] == r["threads"]), machine["threads"][-1])
    slots = r["particles"] * r["pairs_per_particle"] * r["steps"]  # pair-slot visits over the run
    row = {"threads": r["threads"], "particle_steps_per_second": r["particle_steps_per_second"]}
    for phase, per in model.items():
        sec = r["phase_seconds"][phase]
        rate = slots / sec
        row[phase] = {"seconds": sec, "slots_per_second": rate, "ns_per_slot": 1e9 / rate,
                      "gflop_per_s": rate * per["flops"] / 1e9, "gb_per_s": rate * per["bytes"] / 1e9,
                      "fraction_of_peak_flops": rate * per["flops"] / 1e9 / m["fma_gflop_per_s"],
                      "fraction_of_triad_bandwidth": rate * per["bytes"] / 1e9 / m["triad_gb_per_s"]}
        print(f"{r['threads']} thread(s), {phase}: {1e9 / rate:.2f} ns per slot, "
              f"{row[phase]['gflop_per_s']:.2f} GFLOP/s ({100 * row[phase]['fraction_of_peak_flops']:.0f} % of peak), "
              f"≥ {row[phase]['gb_per_s']:.2f} GB/s ({100 * row[phase]['fraction_of_triad_bandwidth']:.0f} % of triad)")
    res["rows"].append(row)
json.dump(res, open(sys.argv[2], "w"), indent=1)
PY
rm -f "$rows"
echo "wrote $out/ceiling.json"
