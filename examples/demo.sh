#!/usr/bin/env bash
# The main job on the simulated hand, end to end (run by `make demo`), in about 9 minutes on 2 CPU cores with bf16 units (install included; docs/speed.md):
#   1. record demonstrations by (scripted) hand-by-hand teaching,
#   2. the paper's tactile ablation without learning: one taught demonstration replayed by lerobot-eval on
#      held-out seeds under each controller mode (position = w/o Tactile, force = w/o CoP, force_cop = DexTac),
#   3. a learned smoke run: dextac_act trained briefly on the demonstrations and evaluated the same way; it
#      checks the learning pipeline end to end and is far too small to succeed (the paper: 90 demonstrations,
#      2k steps; `make experiments`),
#   4. the outcome tables.
# Scale DEMO_EPISODES, TRAIN_STEPS and EVAL_EPISODES up for real experiments.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
BIN=$(dirname "$PY")
D=${DEMO_DIR:-outputs/demo}
SIZE=${DEMO_SIZE:-30}
DEMO_EPISODES=${DEMO_EPISODES:-6}
TRAIN_STEPS=${TRAIN_STEPS:-100}
EVAL_EPISODES=${EVAL_EPISODES:-6}
EVAL_SEED=${EVAL_SEED:-1000}  # held out: demonstrations and tuning use seeds below 1000
export MUJOCO_GL=${MUJOCO_GL:-egl} HF_HUB_OFFLINE=1 SVT_LOG=1

# Each step's output goes to its log in $D; the screen shows one progress bar per step (examples/progress_step.py).
step() { "$PY" examples/progress_step.py "$@" || exit 1; }

rm -rf "$D"
mkdir -p "$D"
echo "== 1/4 recording $DEMO_EPISODES demonstrations (${SIZE} mL, seeds 0-$((DEMO_EPISODES - 1))) =="
step --label="demonstrations" --total="$DEMO_EPISODES" --log="$D/demos.log" \
  --lines="$D/data/.dextac_${SIZE}ml.parts/part*/meta/dextac_episodes.jsonl" -- \
  "$BIN/lerobot-dextac-demos" --sizes="[$SIZE]" --dataset.num_episodes="$DEMO_EPISODES" \
  --dataset.root="$D/data/dextac_${SIZE}ml" --workers=2

LAST=$((EVAL_SEED + EVAL_EPISODES - 1))
echo "== 2/4 one taught demonstration (seed 0) replayed by lerobot-eval, seeds $EVAL_SEED-$LAST, per controller mode =="
"$BIN/lerobot-dextac-replay-policy" --syringe_ml="$SIZE" --seed=0 --out="$D/replay" > "$D/replay.log" 2>&1 \
  || { tail -20 "$D/replay.log"; exit 1; }
for mode in position force force_cop; do
  step --label="replay, $mode" --total="$EVAL_EPISODES" --log="$D/eval_replay_$mode.log" \
    --lines="$D/eval/replay_$mode/dextac_outcomes/*.jsonl" -- \
    "$BIN/lerobot-eval" --policy.path="$D/replay" --policy.device=cpu --env.type=dextac_syringe \
    --env.syringe_ml="$SIZE" --env.controller.mode="$mode" --eval.n_episodes="$EVAL_EPISODES" --eval.batch_size=2 \
    --seed="$EVAL_SEED" --output_dir="$D/eval/replay_$mode"
done

echo "== 3/4 learned smoke run: dextac_act, $TRAIN_STEPS steps on the $DEMO_EPISODES demonstrations, then lerobot-eval =="
step --label="training steps" --total="$TRAIN_STEPS" --log="$D/train.log" --last='step:([0-9]+) ' -- \
  "$BIN/lerobot-train" --config_path=configs/policy/dextac_act.yaml \
  --dataset.repo_id="local/dextac_${SIZE}ml" --dataset.root="$D/data/dextac_${SIZE}ml" \
  --output_dir="$D/train" --steps="$TRAIN_STEPS" --save_freq="$TRAIN_STEPS" --log_freq=10 \
  --num_workers=0 --wandb.enable=false
CKPT="$D/train/checkpoints/last/pretrained_model"
# Eager inference: over a few episodes the one-off torch.compile (about 35 s per process) costs more than it saves.
# No --env.controller.mode: the checkpoint's own (dextac_act.yaml's flags: force_cop).
step --label="learned, force_cop" --total=2 --log="$D/eval_learned.log" \
  --lines="$D/eval/learned_smoke/dextac_outcomes/*.jsonl" -- \
  "$BIN/lerobot-eval" --policy.path="$CKPT" --policy.device=cpu --policy.compile_inference=false \
  --env.type=dextac_syringe --env.syringe_ml="$SIZE" \
  --eval.n_episodes=2 --eval.batch_size=2 --seed="$EVAL_SEED" --output_dir="$D/eval/learned_smoke"

echo "== 4/4 outcome tables (F/P/S per syringe size; logs in $D/*.log) =="
echo "-- the tactile ablation, one demonstration replayed on held-out seeds (w/o Tactile / w/o CoP / DexTac) --"
"$BIN/lerobot-dextac-report" --eval_dirs="[$D/eval/replay_position,$D/eval/replay_force,$D/eval/replay_force_cop]" \
  --labels="[position (w/o Tactile),force (w/o CoP),force_cop (DexTac)]" --reasons=true
echo
echo "-- learned smoke run ($DEMO_EPISODES demonstrations, $TRAIN_STEPS steps: a pipeline check, not a result) --"
"$BIN/lerobot-dextac-report" --eval_dirs="[$D/eval/learned_smoke]" --labels="[dextac_act smoke (force_cop)]"
echo
echo "Learned policies at the paper's scale (90 demonstrations, 2k steps, 20 trials per cell): docs/results/report.md."
echo "Tables I-II take about 2 h on 2 CPU cores (lerobot-dextac-experiments --suite=ablation_zero_shot --scale=paper), every"
echo "suite about 11 h (make experiments); both resume where they stopped (docs/experiments.md)."
