#!/usr/bin/env bash
# `make paper-scale`: the commit-sized copy of a pipeline's derived tables (data/paper-scale), so that every
# `make figures` can show the paper-scale runs without their frames (issue 13). From the pipeline's data
# directory (default data/pipelines/sensitivity) it
#   1. analyses every recorded study run with the pipeline's own settings files (settings/channel*.args: the
#      main analysis from the steady start and each re-analysis: criteria, kinetic frames, the common window),
#      skipping analyses newer than their run, and times the re-analyses;
#   2. sweeps the baseline variant's runs (the laws across F_D, Table I);
#   3. copies plan.json (its data and reports paths pointed at the copy), settings/, scenes/, analysis/, sweep/
#      and per run summary.json, manifest.json, scene.toml, packing.json and thermo.csv, and for a run that has
#      not finished (no summary.json) its checkpoint, gzipped, with a note of how to resume it.
# A run still being written is analysed over its closed Parquet parts.
set -euo pipefail
src=${1:-data/pipelines/sensitivity}
dst=${2:-data/paper-scale}
bin=${BIN:-target/release/plugflow}
[ -f "$src/plan.json" ] || { echo "paper-scale: $src/plan.json missing: plan the pipeline first" >&2; exit 1; }

runs=$(python3 -c "import json,sys; print(' '.join(r['name'] for r in json.load(open(sys.argv[1]))['runs'] if r['kind']=='study'))" "$src/plan.json")
baseline=$(python3 -c "
import json,sys
rs=[r for r in json.load(open(sys.argv[1]))['runs'] if r['kind']=='study']
v=rs[0].get('variant')
print(' '.join(r['name'] for r in rs if r.get('variant')==v))" "$src/plan.json")

timing="$src/reanalysis-seconds.csv"
echo "run,analysis,seconds" > "$timing"
for r in $runs; do
  run="$src/runs/$r"
  [ -d "$run/particles.parquet" ] || { echo "paper-scale: $r has no frames yet, skipped" >&2; continue; }
  for args in "$src"/settings/channel*.args; do
    name=$(basename "$args" .args); name=${name#channel}; name=${name#-}
    out="$src/analysis/$r${name:+/$name}"
    if [ -f "$out/channel.json" ] && [ "$out/channel.json" -nt "$run/thermo.csv" ]; then continue; fi
    mkdir -p "$out"
    t0=$(date +%s.%N)
    if ! "$bin" analyze channel "$run" $(cat "$args") --out "$out" 2> "$out.log"; then
      # Not an error of the copy: a run too short for the common window, say. Its other analyses go on.
      echo "paper-scale: $r (${name:-main}) not analysed: $(tail -n 1 "$out.log")" >&2
      rm -f "$out/channel.json"
      continue
    fi
    echo "$r,${name:-main},$(python3 -c "print(round($(date +%s.%N) - $t0, 3))")" >> "$timing"
  done
done
dirs=""
for r in $baseline; do [ -f "$src/analysis/$r/channel.json" ] && dirs="$dirs $src/analysis/$r"; done
if [ -n "$dirs" ]; then
  "$bin" analyze sweep $dirs $(cat "$src/settings/channel.args") --out "$src/sweep" 2> "$src/sweep.log" || cat "$src/sweep.log"
fi

rm -rf "$dst"
mkdir -p "$dst/runs"
cp -r "$src/settings" "$src/scenes" "$src/analysis" "$dst/"
[ -d "$src/sweep" ] && cp -r "$src/sweep" "$dst/"
rm -f "$dst"/analysis/*.log "$dst"/analysis/*/*.log
cp "$timing" "$dst/"
python3 - "$src/plan.json" "$dst/plan.json" "$dst" <<'EOF'
import json, sys
plan = json.load(open(sys.argv[1]))
plan["data"] = sys.argv[3]
plan["reports"] = "reports/" + sys.argv[3].rstrip("/").split("/")[-1]
json.dump(plan, open(sys.argv[2], "w"), indent=2, ensure_ascii=False)
open(sys.argv[2], "a").write("\n")
EOF
for r in $runs; do
  run="$src/runs/$r"
  [ -d "$run" ] || continue
  mkdir -p "$dst/runs/$r"
  for f in summary.json manifest.json scene.toml packing.json thermo.csv; do
    [ -f "$run/$f" ] && cp "$run/$f" "$dst/runs/$r/"
  done
  if [ ! -f "$run/summary.json" ] && [ -f "$run/checkpoint.bin" ]; then
    gzip -9 -c "$run/checkpoint.bin" > "$dst/runs/$r/checkpoint.bin.gz"
    step=$(python3 -c "import csv,sys; rows=list(csv.DictReader(open(sys.argv[1]))); print(rows[-1]['step'])" "$run/thermo.csv")
    cat > "$dst/runs/$r/RESUME.md" <<EOF
# $r: not finished

Recorded to step $step of the scene's run.steps when this copy was made; the analyses here cover what was
recorded (their steady verdicts say whether that was enough). The frames are not in the repository, so
\`plugflow resume\` (which continues a whole run directory bit for bit) cannot be used from this copy alone.
To continue the developed flow from this checkpoint as a new run:

    gunzip -c $dst/runs/$r/checkpoint.bin.gz > /tmp/$r.checkpoint.bin
    target/release/plugflow simulate $dst/runs/$r/scene.toml --initial /tmp/$r.checkpoint.bin \\
        --steps N --out data/runs/$r-continued --threads 1

(the same scene, started from the checkpoint's particles; statistically the same flow, not the same noise).
EOF
  fi
done
du -sh "$dst"
