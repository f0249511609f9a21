# Paper's purely tactile experiment ("without visual"): six tactile images and joint angles, no RGB.
policy:
  type: dextac_act
  use_rgb: false
  use_tactile: true
  use_force_correction: true
  use_cop_correction: true
  device: cpu
  push_to_hub: false
batch_size: 8
steps: 2000  # the paper trains for 2k gradient steps
save_freq: 1000
