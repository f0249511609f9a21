#!/usr/bin/env bash
# The main job on the simulated hand, end to end (run by `make demo`):
#   1. record demonstrations by (scripted) hand-by-hand teaching,
#   2. train dextac_act briefly on them,
#   3. evaluate it with lerobot-eval under each controller mode of the paper's ablation,
#   4. print the F/P/S outcome table.
# Sizes are kept small so it finishes in minutes on 2 CPU cores; scale DEMO_EPISODES, TRAIN_STEPS and
# EVAL_EPISODES up for real experiments (the paper: 30 demonstrations per size, 2k steps, 20 trials).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
BIN=$(dirname "$PY")
D=${DEMO_DIR:-outputs/demo}
SIZE=${DEMO_SIZE:-30}
DEMO_EPISODES=${DEMO_EPISODES:-10}
TRAIN_STEPS=${TRAIN_STEPS:-200}
EVAL_EPISODES=${EVAL_EPISODES:-4}
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1

rm -rf "$D"
mkdir -p "$D"
echo "== 1/4 recording $DEMO_EPISODES demonstrations (${SIZE} mL) =="
"$BIN/lerobot-dextac-demos" --sizes="[$SIZE]" --dataset.num_episodes="$DEMO_EPISODES" \
  --dataset.root="$D/data/dextac_${SIZE}ml" --workers=2

echo "== 2/4 training dextac_act for $TRAIN_STEPS steps =="
"$BIN/lerobot-train" --config_path=configs/policy/dextac_act.yaml \
  --dataset.repo_id="local/dextac_${SIZE}ml" --dataset.root="$D/data/dextac_${SIZE}ml" \
  --output_dir="$D/train" --steps="$TRAIN_STEPS" --save_freq="$TRAIN_STEPS" --log_freq=50 \
  --num_workers=0 --wandb.enable=false
CKPT="$D/train/checkpoints/last/pretrained_model"

echo "== 3/4 evaluating with lerobot-eval ($EVAL_EPISODES episodes per controller mode) =="
# Eager inference: over 4 episodes the one-off torch.compile (about 35 s per process) costs more than it
# saves (53 s against 88 s per mode here); longer evals should keep the default.
for mode in position force force_cop; do
  "$BIN/lerobot-eval" --policy.path="$CKPT" --policy.device=cpu --policy.compile_inference=false \
    --env.type=dextac_syringe --env.syringe_ml="$SIZE" --env.controller="$mode" \
    --eval.n_episodes="$EVAL_EPISODES" --eval.batch_size=1 --output_dir="$D/eval/$mode"
done

echo "== 4/4 outcome table =="
"$BIN/lerobot-dextac-report" "$D/eval/position" "$D/eval/force" "$D/eval/force_cop"
