#!/usr/bin/env bash
# Train the committed checkpoints in two background queues (one CPU thread each):
# first the full AVGCN model of every fold, then the ablation variants. Resumable: rerun it.
#   bash scripts/train_queue.sh DATA_DIR
set -euo pipefail
data=${1:?usage: train_queue.sh DATA_DIR}
mkdir -p logs
q() { python scripts/train_all.py --data "$data" --resume --scenes $1 --variants avgcn \
        && python scripts/train_all.py --data "$data" --resume --scenes $1 --variants vgcn gcn agcn; }
q "eth hotel univ" > logs/train_a.log 2>&1 &
q "zara1 zara2" > logs/train_b.log 2>&1 &
wait
