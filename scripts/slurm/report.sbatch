#!/usr/bin/env bash
# After the array: rebuild the ablation's tables and figures (and results/claims.md) from every
# finished run. Submitted by scripts/slurm/submit.sh with --dependency=afterok on the array.
#SBATCH --job-name=modskill-report
#SBATCH --cpus-per-task=2
set -euo pipefail
: "${MODSKILL_BIN:?}" "${ABLATION:?}" "${CONFIG:?}" "${SEEDS:?}" "${RESULTS:?}"
exec "$MODSKILL_BIN" ablation "$ABLATION" --config "$CONFIG" --seeds "$SEEDS" --results "$RESULTS" --report
