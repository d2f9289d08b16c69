#!/usr/bin/env bash
# One cell of an ablation grid per array task: task i trains the i-th line of
# `modskill ablation ABLATION --cells`. Submitted by scripts/slurm/submit.sh, which sizes the
# array and passes MODSKILL_BIN, ABLATION, CONFIG, SEEDS and RESULTS. Jobs run the built binary:
# none of them compiles, so none fights over a cargo target dir.
#SBATCH --job-name=modskill-cell
#SBATCH --cpus-per-task=2
set -euo pipefail
: "${MODSKILL_BIN:?}" "${ABLATION:?}" "${CONFIG:?}" "${SEEDS:?}" "${RESULTS:?}" "${SLURM_ARRAY_TASK_ID:?}"
grid=("$MODSKILL_BIN" ablation "$ABLATION" --config "$CONFIG" --seeds "$SEEDS" --results "$RESULTS")
read -r variant seed < <("${grid[@]}" --cells | sed -n "$((SLURM_ARRAY_TASK_ID + 1))p")
echo "task $SLURM_ARRAY_TASK_ID: $ABLATION $variant, seed index $seed, on $(hostname)"
exec "${grid[@]}" --only "$variant" --seed "$seed"
