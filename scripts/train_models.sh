#!/usr/bin/env bash
# Reproduces the shipped SPM and PCN weights (issue 4; models/MODEL_CARD.md):
# training data from procedural buildings, then both networks on the same
# data with the same schedule, side by side (one LibTorch thread each on a
# 2-core machine), then the evaluation table and pictures.
#
#   scripts/train_models.sh [BUILD_DIR]
#
# Every step is resumable: finished data shards are kept, and each training
# run resumes from its last epoch checkpoint in runs/. Environment overrides:
# BUILDINGS (160), EPOCHS (12), DATA (data/spm), HEAD_DATA (data/spm_m44).
set -euo pipefail
BIN=${1:-build}/bin
DATA=${DATA:-data/spm}
BUILDINGS=${BUILDINGS:-160}
EPOCHS=${EPOCHS:-12}

"$BIN/predrecon-spm-data" --out="$DATA" --buildings="$BUILDINGS" --views=5 --seed=1 --flights=shipped
for scene in palace village_house; do
  "$BIN/predrecon-spm-data" --out="data/spm_$scene" --scene="$scene" --buildings=1 --views=3 --seed=7 --flights=shipped
done

common=(--data="$DATA" --epochs="$EPOCHS" --batch=8 --lr=1e-3 --lr_decay=0.7 --lr_step=4 --seed=1
        --input_points=1024 --target_points=1024 --fine_points=1024 --threads=1)
"$BIN/predrecon-train-spm" "${common[@]}" --arch=spm --model_id=predrecon-spm --out=runs/spm > runs/spm.log 2>&1 &
spm=$!
"$BIN/predrecon-train-spm" "${common[@]}" --arch=pcn --model_id=predrecon-pcn --out=runs/pcn > runs/pcn.log 2>&1 &
pcn=$!
wait "$spm" "$pcn"
cp runs/pcn/best.weights models/pcn.weights

# The SPM's confidence head (docs/spm.md, issue 13): trained alone on the
# frozen SPM, on the mission-like set's first 704 buildings (its first 44
# shards; HEAD_DATA overrides the folder).
HEAD_DATA=${HEAD_DATA:-data/spm_m44}
"$BIN/predrecon-spm-data" --out="$HEAD_DATA" --buildings=704 --views=5 --seed=20001
"$BIN/predrecon-train-spm" --data="$HEAD_DATA" --out=runs/spm_conf --init_weights=runs/spm/best.weights \
  --confidence_hidden=32 --confidence_distance_m=0.5 --train=confidence --epochs=2 --batch=8 --lr=3e-3 \
  --lr_decay=0.5 --lr_step=1 --input_points=2048 --target_points=16384 --fine_points=2048 --threads=1 \
  --max_val_pairs=200 --model_id=predrecon-spm > runs/spm_conf.log 2>&1
cp runs/spm_conf/best.weights models/spm.weights

"$BIN/predrecon-eval-spm" --data="$DATA" --spm_weights=models/spm.weights --pcn_weights=models/pcn.weights \
  --threads=1 --markdown=docs/spm_eval_table.md --pictures=docs/images/spm \
  --picture_data=data/spm_palace,data/spm_village_house
