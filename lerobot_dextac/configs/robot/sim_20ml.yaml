# lerobot-record config: simulated GX11 + BioTip hand, 20 mL syringe, hand-by-hand teaching
# (scripted teacher). Usage (headless; any field can be overridden on the command line):
#   MUJOCO_GL=egl lerobot-record --config_path=configs/robot/sim_20ml.yaml \
#     --dataset.root=data/rec_20ml --dataset.num_episodes=2
robot:
  type: gex_dextac
  backend: sim
  mode: teaching
  world_id: gx11
  syringe_ml: 20
  seed: 0
  start: open
  fixed_camera_hw: [96, 128]
  tactile_hw: [96, 128]
  max_joint_step_rad: 0.1
  max_force_n: 6.0
  max_cop_mm: 9.0
teleop:
  type: gex_kinesthetic
  world_id: gx11
  hold_frames: null  # hold the final pose until the next episode begins
  new_demo_after_pause_s: null
dataset:
  repo_id: local/dextac_20ml
  single_task: Grasp the 20 mL syringe and push its plunger to the stop
  fps: 30
  episode_time_s: 7
  reset_time_s: 0
  num_episodes: 2
  push_to_hub: false
  video: true
play_sounds: false
