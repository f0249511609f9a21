# Paper's "w/o CoP" (KineDex-style): same inputs and network as DexTac; the controller omits the CoP
# correction (use_cop_correction travels with the checkpoint for the deployment code).
policy:
  type: dextac_act
  use_rgb: true
  use_tactile: true
  use_force_correction: true
  use_cop_correction: false
  device: cpu
  push_to_hub: false
batch_size: 8
num_workers: 0  # fastest on 2 CPU cores (docs/policy.md, end to end); raise it where cores are spare
steps: 2000  # the paper trains for 2k gradient steps
save_freq: 1000
