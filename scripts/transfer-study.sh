#!/usr/bin/env bash
# The transfer study (results/transfer/, README "Transfer"): SD1 and MD at the quick config,
# 3 seeds, trained without domain randomization (the discriminator ablation's runs) and with every
# term on at its default range (configs/quick-randomized.toml), each evaluated at home, on MuJoCo
# Menagerie's A1 and with Menagerie's contact settings alone on the built-in A1; the Go2's quick
# SD1 the same way (configs/go2-quick.toml, configs/go2-quick-randomized.toml, Menagerie's Go2).
# Resumable: rerun to continue or to rebuild the tables; finished runs are not trained again.
#
#   scripts/transfer-study.sh MENAGERIE_CHECKOUT [results/transfer]
#   MODSKILL=target/release/modskill scripts/transfer-study.sh ...   # an already built binary
#
# Skill identity needs each run's checkpoint.bin (its discriminators); the committed runs keep
# only policy.bin, so a fresh clone measures identity only for the runs it trains itself.
set -euo pipefail
menagerie=${1:?usage: scripts/transfer-study.sh MENAGERIE_CHECKOUT [OUT]}
out=${2:-results/transfer}
read -r -a modskill <<< "${MODSKILL:-cargo run --release --}"
# Menagerie's files are its own: the mesh-free copies stay out of the repository.
mesh_free="${TMPDIR:-/tmp}/modskill-menagerie-mesh-free"
python3 scripts/menagerie-mesh-free.py "$menagerie" "$mesh_free"

# robot → (nominal config and results, randomized config, variants, other physics)
study() {
    local robot=$1 nominal_config=$2 nominal_results=$3 randomized_config=$4 model=$5
    shift 5
    local variants=("$@")
    local runs=()
    for v in "${variants[@]}"; do
        "${modskill[@]}" ablation discriminator --config "$nominal_config" --results "$nominal_results" --only "$v"
        "${modskill[@]}" ablation discriminator --config "$randomized_config" --results "$out/$robot-randomized" --only "$v"
        for seed in 1 2 3; do
            runs+=(--run "$nominal_results/discriminator/runs/$v-seed$seed")
        done
        for seed in 1 2 3; do
            runs+=(--run "$out/$robot-randomized/discriminator/runs/$v-seed$seed")
        done
    done
    "${modskill[@]}" compare "${runs[@]}" --out "$out/$robot.md" \
        --transfer "model=$model" --transfer "cone=elliptic,impratio=100"
    # The randomized runs' own ablation report: coverage table (with the transfer rows the
    # comparison left in their folders), claims, galleries.
    "${modskill[@]}" ablation discriminator --config "$randomized_config" --results "$out/$robot-randomized" \
        --only "${variants[0]}" --report
}

study a1 configs/quick.toml results configs/quick-randomized.toml "$mesh_free/unitree_a1/scene.xml" sd1 md
study go2 configs/go2-quick.toml results/go2 configs/go2-quick-randomized.toml \
    "$mesh_free/unitree_go2/scene.xml" sd1
