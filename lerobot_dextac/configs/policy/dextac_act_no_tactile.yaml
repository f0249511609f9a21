# Paper's "w/o Tactile" (vision-based ACT): RGB image and joint angles only (no tactile image, no
# force/CoP input); the controller disregards the predicted force and CoP.
policy:
  type: dextac_act
  use_rgb: true
  use_tactile: false
  state_includes_force_cop: false
  use_force_correction: false
  use_cop_correction: false
  device: cpu
  push_to_hub: false
batch_size: 8
num_workers: 0  # fastest on 2 CPU cores (docs/policy.md, end to end); raise it where cores are spare
steps: 2000  # the paper trains for 2k gradient steps
save_freq: 1000
