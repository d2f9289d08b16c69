#!/usr/bin/env bash
# Submits an ablation grid to Slurm: one array task per (variant, seed) cell, then the report
# job once all have succeeded. Prints the two job ids.
#
#   scripts/slurm/submit.sh ABLATION [CONFIG] [SEEDS] [RESULTS]
#
# e.g. SBATCH_PARTITION=cpu scripts/slurm/submit.sh discriminator configs/quick.toml 3 results
# (sbatch's own environment variables, SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_TIMELIMIT, …,
# pass cluster options through).
# Build first (`cargo build --release`): the jobs run target/release/modskill (or $MODSKILL_BIN).
# The policy ablation's MLP cell shares the discriminator ablation's MD run folder when both
# exist: submit the policy grid after the discriminator grid has finished (or with
# --dependency), since a run folder is trained by one process at a time.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
ablation=${1:?usage: submit.sh ABLATION [CONFIG] [SEEDS] [RESULTS]}
config=${2:-configs/quick.toml}
seeds=${3:-3}
results=${4:-results}
bin=${MODSKILL_BIN:-$root/target/release/modskill}
[ -x "$bin" ] || { echo "submit.sh: no binary at $bin: run \`cargo build --release\` first" >&2; exit 1; }
abs() { case "$1" in /*) echo "$1" ;; *) echo "$PWD/$1" ;; esac; }
config=$(abs "$config")
results=$(abs "$results")
cells=$("$bin" ablation "$ablation" --config "$config" --seeds "$seeds" --results "$results" --cells | wc -l)
[ "$cells" -gt 0 ] || { echo "submit.sh: the grid has no cells" >&2; exit 1; }
export MODSKILL_BIN="$bin" ABLATION="$ablation" CONFIG="$config" SEEDS="$seeds" RESULTS="$results"
logs="$results/slurm-logs"
mkdir -p "$logs"
array=$(sbatch --parsable --export=ALL --chdir="$root" --array="0-$((cells - 1))" \
    --output="$logs/$ablation-%A_%a.out" "$here/ablation.sbatch")
report=$(sbatch --parsable --export=ALL --chdir="$root" --dependency="afterok:${array%%;*}" --kill-on-invalid-dep=yes \
    --output="$logs/$ablation-report-%j.out" "$here/report.sbatch")
echo "$array $report"
