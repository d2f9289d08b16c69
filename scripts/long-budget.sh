#!/usr/bin/env bash
# The longer budget (README, "A longer budget"): MD and SD1 at configs/long.toml, two seeds each,
# trained two cells at a time with one thread each (1.19× the throughput of one cell on both of
# this machine's cores), then the report, the comparison with the quick runs at 16 skills, and
# the long runs evaluated from the drop.
# Resumable: rerun it; finished cells are skipped and interrupted ones continue from their
# checkpoint, which is committed with results/long/ (.gitignore) so that a new checkout has it.
#
#   scripts/long-budget.sh                    # train what is left, then report and compare
#   MODSKILL=/path/to/modskill scripts/long-budget.sh
#   LOGS=/tmp scripts/long-budget.sh          # where each lane's output goes (default: /tmp)
set -euo pipefail
cd "$(dirname "$0")/.."
read -r -a modskill <<< "${MODSKILL:-target/release/modskill}"
logs=${LOGS:-/tmp}
long=(--config configs/long.toml --seeds 2 --results results/long)
cell() { RAYON_NUM_THREADS=1 "${modskill[@]}" ablation discriminator "${long[@]}" --only "$1" --seed "$2"; }

# Two lanes, each pairing a costlier MD cell with a cheaper SD1 one.
(cell sd1 1 && cell md 0) > "$logs/long-lane-a.log" 2>&1 &
lane_a=$!
(cell md 1 && cell sd1 0) > "$logs/long-lane-b.log" 2>&1 &
lane_b=$!
# Both lanes are waited for, so that a failed one does not leave the other training unseen.
failed=0
wait "$lane_a" || { echo "lane a stopped (interrupted or failed): $logs/long-lane-a.log" >&2; failed=1; }
wait "$lane_b" || { echo "lane b stopped (interrupted or failed): $logs/long-lane-b.log" >&2; failed=1; }
[ "$failed" = 0 ] || exit 1

"${modskill[@]}" ablation discriminator "${long[@]}" --report
quick_runs=() long_runs=()
for variant in md sd1; do
    for seed in 1 2 3; do quick_runs+=(--run "results/discriminator/runs/$variant-seed$seed"); done
    for seed in 1 2; do long_runs+=(--run "results/long/discriminator/runs/$variant-seed$seed"); done
done
"${modskill[@]}" compare --skills 16 --config configs/quick.toml "${quick_runs[@]}" "${long_runs[@]}" \
    --out results/long/budget.md
# The long runs again from the drop onto the ground, where training episodes start (README).
"${modskill[@]}" compare --settle 0 "${long_runs[@]}" --out results/long/from-the-drop.md
