#!/usr/bin/env bash
# The reward-scale study (README, "The reward's scale"): SD1 and MD at the quick config with the DC
# motors, under each reading of how Table I's penalties weigh against the skill reward, then one
# table of all of them under shared coverage bounds. Resumable: rerun to continue or to rebuild
# the table; finished runs are not trained again.
#
#   scripts/reward-scale.sh [results/reward_scale]
#   MODSKILL=target/release/modskill scripts/reward-scale.sh   # an already built binary
set -euo pipefail
out=${1:-results/reward_scale}
read -r -a modskill <<< "${MODSKILL:-cargo run --release --}"

# reading name → the [skills] overrides that make it. The third reading is the default config,
# so its runs are the discriminator ablation's SD1 and MD cells (trained there, not twice).
declare -A readings=(
    [dt-penalties]="skills.scale_by_dt=false skills.clip_total_at_zero=false"
    [as-printed]="skills.scale_by_dt=true skills.clip_total_at_zero=false"
)
runs=()
for reading in dt-penalties as-printed; do
    sets=()
    for s in ${readings[$reading]}; do sets+=(--set "$s"); done
    for disc in sd1 md; do
        dir="$out/$reading/$disc-seed1"
        "${modskill[@]}" train --config configs/quick.toml --discriminator "$disc" "${sets[@]}" --out "$dir"
        runs+=(--run "$dir")
    done
done
for disc in sd1 md; do
    "${modskill[@]}" ablation discriminator --config configs/quick.toml --only "$disc"
    runs+=(--run "results/discriminator/runs/$disc-seed1")
done
"${modskill[@]}" compare "${runs[@]}" --config configs/quick.toml --out "$out/comparison.md"
