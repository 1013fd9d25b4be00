#!/usr/bin/env bash
# The pipeline's wiring, end to end, on tests/pipeline/tiny.toml (seconds of simulation; part of `make test`):
#
# 1. `make figures` builds every run, analysis, figure and the report of the tiny pipeline, in parallel; the scan
#    run that is meant to blow up is recorded as failed with plugflow's stability error instead of failing make.
# 2. Nothing is left to do afterwards (`make -n` prints no command).
# 3. A new binary with the same engine redraws figures only; a changed engine reruns every simulation; a changed
#    analysis setting reruns analyses and figures but no simulation; a new driving force adds exactly its runs
#    (checked with `make -n`).
# 4. The HTML report opens in headless Chromium with every figure loaded (the page counts its broken images into
#    <body data-figures-broken=...>), and a screenshot is taken; a figure removed on purpose must be reported as
#    broken, so the check itself is shown to fail when it should.
set -euo pipefail
repo=$(cd "$(dirname "$0")/../.." && pwd)
cd "$repo"
work=$(mktemp -d /tmp/plugflow-pipeline-check.XXXXXX)
trap 'rm -rf "$work"' EXIT
fail() { echo "pipeline check: FAILED: $*" >&2; exit 1; }

# The pipeline file is copied (so it can be edited), its scene paths made absolute.
sed "s|\.\./\.\./pipelines/scenes/|$repo/pipelines/scenes/|" tests/pipeline/tiny.toml > "$work/tiny.toml"
vars=(PIPELINE=tiny PIPELINE_FILE="$work/tiny.toml" PIPELINE_DATA="$work/data" PIPELINE_REPORTS="$work/reports"
  STAMPS="$work/stamps" JOBS=2)

echo "pipeline check: make figures on the tiny pipeline"
make --no-print-directory figures "${vars[@]}" > "$work/make.log" 2>&1 || { cat "$work/make.log"; fail "make figures"; }

plan="$work/data/plan.json"
figures=$(python3 -c 'import sys; print(" ".join(l.split(":")[0] for l in open(sys.argv[1]) if l.startswith(sys.argv[2]) and ".png:" in l))' \
  "$work/data/pipeline.mk" "$work/reports/")
count=0
for png in $figures; do
  [[ -s "$png" && -s "${png%.png}.svg" ]] || fail "figure $png (or its SVG) missing"
  count=$((count + 1))
done
(( count >= 17 )) || fail "only $count figures planned, expected the 17 of the tiny pipeline"
for f in report.md index.html speed-accuracy.csv; do [[ -s "$work/reports/$f" ]] || fail "$f missing"; done
[[ -s "$work/data/sweep/sweep.json" ]] || fail "sweep.json missing"
grep -q '^failed' "$work/data/runs/scan-suspension-velocity-verlet-dt0.05/outcome" \
  || fail "the Δt = 0.05 scan run should have been recorded as failed"
grep -q 'ran away' "$work/data/runs/scan-suspension-velocity-verlet-dt0.05/error.txt" \
  || fail "the failed scan run's error.txt does not name the instability"
grep -q 'failed' "$work/reports/speed-accuracy.csv" || fail "speed-accuracy.csv lists no failed run"
# The splitting integrator (BAOAB order) solves the lubrication friction exactly: the Δt that blows up velocity Verlet runs.
grep -qx 'ok' "$work/data/runs/scan-suspension-baoab-splitting-dt0.05/outcome" \
  || fail "the splitting integrator did not run the Δt = 0.05 suspension: $(cat "$work/data/runs/scan-suspension-baoab-splitting-dt0.05/error.txt" 2>/dev/null)"
echo "pipeline check: $count figures, report, sweep and scans written"

dry() { make --no-print-directory -n figures "${vars[@]}" 2>&1; }
out=$(dry)
if grep -qE 'plugflow (simulate|analyze|report)' <<<"$out"; then
  echo "$out"; fail "a second make has work left to do"
fi

# A new binary with the same engine and analysis code (a report change): figures again, nothing else.
touch target/release/plugflow
out=$(dry)
grep -q 'plugflow report figure' <<<"$out" || { echo "$out"; fail "a new binary redraws no figure"; }
if grep -qE 'plugflow (simulate|analyze)' <<<"$out"; then echo "$out"; fail "a new binary with the same engine reran a run or an analysis"; fi
# A changed engine (its stamp no longer matching the sources): every simulation again.
echo changed > "$work/stamps/engine"
out=$(dry)
sims=$(grep -c 'plugflow simulate' <<<"$out" || true)
# Every run of the plan: the studies and plain runs, and the scans (two integrators × their Δt values).
planned=$(python3 -c 'import json, sys; print(len(json.load(open(sys.argv[1]))["runs"]))' "$plan")
(( sims == planned )) || { echo "$out"; fail "a changed engine should rerun all $planned simulations, make would run $sims"; }
make --no-print-directory figures "${vars[@]}" > "$work/make.log" 2>&1 || { cat "$work/make.log"; fail "make figures after the engine change"; }
echo "pipeline check: a new binary redraws only figures; a changed engine reruns all $sims simulations"

# An analysis setting: analyses, sweep, figures and page again; no simulation.
sed -i 's/^width = 2.5/width = 2.0/' "$work/tiny.toml"
out=$(dry)
grep -q 'plugflow analyze channel' <<<"$out" || { echo "$out"; fail "the new bin width reruns no analysis"; }
grep -q 'plugflow report page' <<<"$out" || { echo "$out"; fail "the new bin width redraws no report"; }
if grep -q 'plugflow simulate' <<<"$out"; then echo "$out"; fail "an analysis setting reran a simulation"; fi
echo "pipeline check: an analysis setting reruns $(grep -c 'analyze channel' <<<"$out") analyses and no simulation"

# One more driving force: exactly one new simulation.
sed -i 's/^force = \[0.08, 0.12\]/force = [0.08, 0.10, 0.12]/' "$work/tiny.toml"
out=$(dry)
sims=$(grep -c 'plugflow simulate' <<<"$out" || true)
grep -q 'simulate .*planar-p30-f100' <<<"$out" || { echo "$out"; fail "the new force F_D = 0.10 is not simulated"; }
grep -q 'simulate .*planar-p35-f100' <<<"$out" || { echo "$out"; fail "the new force F_D = 0.10 is not simulated"; }
(( sims == 2 )) || { echo "$out"; fail "a new force should add 2 simulations (one per φ), make would run $sims"; }
echo "pipeline check: a new F_D adds exactly its $sims simulations"

# The report in a real browser.
browser=$(command -v chromium || command -v chromium-browser || true)
[[ -n "$browser" ]] || fail "no chromium: .ci/run installs Debian's chromium package"
open_page() {
  "$browser" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run --disable-background-networking \
    --disable-component-update --disable-sync --user-data-dir="$(mktemp -d "$work/chrome.XXXX")" \
    --virtual-time-budget=10000 "$@" 2>/dev/null
}
body() { open_page --dump-dom "file://$work/reports/index.html" | grep -o '<body[^>]*>' || true; }
tag=$(body)
loaded=$(sed -n 's/.*data-figures-loaded="\([0-9]*\)".*/\1/p' <<<"$tag")
broken=$(sed -n 's/.*data-figures-broken="\([0-9]*\)".*/\1/p' <<<"$tag")
[[ -n "$loaded" ]] || fail "the page's figure check did not run in Chromium (body: $tag)"
(( broken == 0 )) || fail "$broken figures did not load: $tag"
(( loaded == count )) || fail "the page shows $loaded figures, the pipeline drew $count"
open_page --screenshot="$work/screenshot.png" --window-size=1200,3000 "file://$work/reports/index.html" >/dev/null
[[ -s "$work/screenshot.png" ]] || fail "Chromium took no screenshot"
mkdir -p "$repo/reports/pipeline-check" && cp "$work/screenshot.png" "$repo/reports/pipeline-check/screenshot.png"
echo "pipeline check: Chromium loaded all $loaded figures (screenshot: reports/pipeline-check/screenshot.png)"

mv "$work/reports/fig04-velocity.png" "$work/fig04-velocity.png"
tag=$(body)
grep -q 'data-figures-broken="1"' <<<"$tag" || fail "a missing figure was not detected by the browser check: $tag"
echo "pipeline check: a removed figure is reported broken, as it must be"
echo "pipeline check: passed"
