#!/usr/bin/env bash
# Generates and evaluates an a4t dataset as Slurm job arrays: SHARDS tasks per stage, each
# `--shard K/N` of the same run, then one merge job (README "Scaling out"). Every shard is
# deterministic per scene index, so a requeued or repeated task rewrites identical bytes.
#
#   DATA=/shared/a4t/ds SCENES=100000 SHARDS=64 bash scripts/cluster/slurm_submit.sh
#
# DATA must be on a filesystem every node sees (paths without spaces). A4T defaults to the
# `a4t` on PATH; CPUS is the cores per task (the generator and the solver use all of them).
set -euo pipefail
: "${DATA:?set DATA to a folder on the shared filesystem}"
SCENES=${SCENES:-10000}
SEED=${SEED:-1}
SHARDS=${SHARDS:-16}
CPUS=${CPUS:-4}
SPLIT=${SPLIT:-test}
A4T=${A4T:-$(command -v a4t)}
last=$((SHARDS - 1))
env_threads="RAYON_NUM_THREADS=$CPUS OMP_NUM_THREADS=$CPUS"

synth=$(sbatch --parsable --job-name=a4t-synth --array="0-$last" --cpus-per-task="$CPUS" \
  --wrap "$env_threads $A4T synth --out $DATA --scenes $SCENES --seed $SEED --shard \$SLURM_ARRAY_TASK_ID/$SHARDS")
merge=$(sbatch --parsable --job-name=a4t-synth-merge --dependency="afterok:$synth" \
  --wrap "$A4T synth --out $DATA --merge-shards")
evaluate=$(sbatch --parsable --job-name=a4t-eval --array="0-$last" --cpus-per-task="$CPUS" \
  --dependency="afterok:$merge" \
  --wrap "$env_threads $A4T eval depth --data $DATA --split $SPLIT --out $DATA/eval --shard \$SLURM_ARRAY_TASK_ID/$SHARDS")
tables=$(sbatch --parsable --job-name=a4t-eval-merge --dependency="afterok:$evaluate" \
  --wrap "$A4T eval merge --out $DATA/eval")
echo "submitted: synth $synth, merge $merge, eval $evaluate, tables $tables ($DATA/eval/table_ii.md)"
