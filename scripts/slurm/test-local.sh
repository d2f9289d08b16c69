#!/usr/bin/env bash
# The cluster path, tested for real, in one command on a fresh machine:
#   scripts/slurm/test-local.sh
# starts a single-node Slurm (local-cluster.sh: installs Slurm and munge with apt when missing),
# submits the smoke discriminator ablation with 2 seeds through submit.sh (an array of 8 cells
# and the dependent report job), waits for both, checks the merged table, and stops the cluster.
# Builds target/release/modskill first when it is missing; the jobs themselves never compile.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
bin=${MODSKILL_BIN:-$root/target/release/modskill}
if [ ! -x "$bin" ]; then
    (cd "$root" && make setup && cargo build --release)
fi
export MODSKILL_BIN="$bin"
export STATE=${STATE:-/tmp/modskill-slurm}
results=$(mktemp -d /tmp/modskill-slurm-results.XXXXXX)
trap '"$here/local-cluster.sh" stop' EXIT
"$here/local-cluster.sh" start
export SLURM_CONF="$STATE/slurm.conf"

read -r array report < <("$here/submit.sh" discriminator "$root/configs/smoke.toml" 2 "$results")
echo "test-local: array job $array, report job $report (results in $results)"
for _ in $(seq 900); do
    [ -z "$(squeue -h -j "$array,$report" 2>/dev/null)" ] && break
    sleep 1
done
state=$(scontrol show job "$report" | grep -o 'JobState=[A-Z]*' | cut -d= -f2)
fail() { echo "test-local: FAILED: $*" >&2; tail -n 20 "$results"/slurm-logs/* >&2 || true; exit 1; }
[ "$state" = COMPLETED ] || fail "the report job ended $state"

table="$results/discriminator/coverage.md"
rows=$(($(wc -l < "$results/discriminator/coverage.csv") - 1))
[ "$rows" -eq 8 ] || fail "coverage.csv has $rows runs, not 4 variants × 2 seeds"
for v in SD1 SD2 SD3 MD; do
    grep '^| %' "$table" | grep -q "| $v |" || fail "no $v column in $table"
done
grep -q '(n = 2)' "$table" || fail "the cells are not over 2 seeds"
# Every row is its own run, trained to the smoke budget by its own array task.
iterations=$(grep -m1 '^iterations' "$root/configs/smoke.toml" | tr -dc 0-9)
runs=$(tail -n +2 "$results/discriminator/coverage.csv" | cut -d, -f3,4 | sort -u)
[ "$(echo "$runs" | wc -l)" -eq 8 ] || fail "coverage.csv's rows are not 8 distinct runs: $runs"
while IFS=, read -r run trained; do
    [ "$trained" -eq "$iterations" ] || fail "$run trained $trained iterations, not smoke's $iterations"
    [ -s "$results/discriminator/$run/policy.bin" ] || fail "$run has no policy.bin"
done <<< "$runs"
grep -q 'MD − .*, n = 2 and 2)' "$results/claims.md" || fail "claims.md does not compare MD over 2 seeds"
logs=$(ls "$results"/slurm-logs/discriminator-*_*.out | wc -l)
[ "$logs" -eq 8 ] || fail "$logs array task logs, not 8"
echo "test-local: passed: 8 cells trained by the array, merged by the report job into $table"
