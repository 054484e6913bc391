#!/usr/bin/env bash
# Retrain the predictors of every fold with the committed attention networks, two at a time
# (one CPU thread each): first AVGCN on every fold, then the ablation variants. Resumable: rerun it.
#   [SCENES="eth hotel"] [VARIANTS="gcn agcn"] bash scripts/train_predictors.sh DATA_DIR [OUT_DIR]
# (default: every fold and variant; OUT_DIR staging/: copy OUT_DIR/*.pt* into avgcn/checkpoints/
# once they are all done)
set -euo pipefail
data=${1:?usage: train_predictors.sh DATA_DIR [OUT_DIR]}
out=${2:-staging}
mkdir -p logs "$out"
for v in ${VARIANTS:-avgcn vgcn gcn agcn}; do for s in ${SCENES:-eth hotel univ zara1 zara2}; do echo "$s $v"; done; done |
  xargs -P 2 -L 1 sh -c 'python scripts/train_all.py --data "$0" --out "$1" --attention-dir avgcn/checkpoints \
      --resume --scenes $2 --variants $3 > "logs/predictor-$2-$3.log" 2>&1' "$data" "$out"
