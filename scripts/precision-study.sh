#!/usr/bin/env bash
# The precision study (README, "Mixed precision"): MD at the quick config, trained with f32 and
# with bf16 products, three seeds each, then one comparison under shared coverage bounds with the
# reward curves of both precisions (mean and band over the seeds). Resumable: rerun to continue
# or to rebuild the comparison; finished runs are not trained again.
#
#   scripts/precision-study.sh [results/precision]
#   MODSKILL=target/release/modskill scripts/precision-study.sh   # an already built binary
set -euo pipefail
out=${1:-results/precision}
read -r -a modskill <<< "${MODSKILL:-cargo run --release --}"
runs=()
for seed in 1 2 3; do
    for precision in f32 bf16; do
        dir="$out/$precision-seed$seed"
        "${modskill[@]}" train --config configs/quick.toml --discriminator md --seed "$seed" \
            --set train.precision="\"$precision\"" --out "$dir"
        runs+=(--run "$dir")
    done
done
"${modskill[@]}" compare "${runs[@]}" --config configs/quick.toml --out "$out/comparison.md"
