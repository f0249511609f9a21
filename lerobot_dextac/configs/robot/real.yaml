# lerobot-record config: the real GX11 hand (Dynamixel XL330, torque off while teaching) with three
# BioTip stereo fingertips (lerobot_dextac/robots/gex_dextac/real_backend.py). Every field can be
# overridden on the command line, e.g. --robot.real.port=/dev/ttyACM0 --robot.id=my_gx11.
#   lerobot-record --config_path=configs/robot/real.yaml --dataset.root=data/real_30ml \
#     --robot.real.port=/dev/ttyUSB0 --dataset.num_episodes=10
robot:
  type: gex_dextac
  backend: real
  mode: teaching
  id: gx11  # calibration file: <calibration_dir or LeRobot's default>/gex_dextac/gx11.json
  world_id: gx11
  syringe_ml: 30  # recorded in the task text only; the real syringe is whatever you hand it
  fixed_camera_hw: [96, 128]
  tactile_hw: [96, 128]
  max_joint_step_rad: 0.1
  max_force_n: 6.0
  max_cop_mm: 9.0
  servo:  # XL330 registers written at connect (the GX11 driver's); lerobot_dextac/servo.py
    current_limit_ma: 800
    goal_current_ma: 300
  real:  # the rig's wiring: --robot.real.<field>=...; lerobot_dextac/robots/gex_dextac/config_real_hand.py
    port: /dev/ttyUSB0  # `lerobot-find-port`
    baudrate: 1000000
    motor_ids: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]  # GX11 joint order: thumb 1-3, index 4-7, middle 8-11
    joint_directions: [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]  # -1 where a horn is mounted reversed
    cameras:  # LeRobot CameraConfigs; a fingertip on one side-by-side device: <finger>_tactile instead of the pair
      fixed_rgb: {type: opencv, index_or_path: /dev/video0, width: 640, height: 480, fps: 30}
      thumb_tactile_left: {type: opencv, index_or_path: 1, width: 640, height: 480, fps: 30}
      thumb_tactile_right: {type: opencv, index_or_path: 2, width: 640, height: 480, fps: 30}
      index_tactile_left: {type: opencv, index_or_path: 3, width: 640, height: 480, fps: 30}
      index_tactile_right: {type: opencv, index_or_path: 4, width: 640, height: 480, fps: 30}
      middle_tactile_left: {type: opencv, index_or_path: 5, width: 640, height: 480, fps: 30}
      middle_tactile_right: {type: opencv, index_or_path: 6, width: 640, height: 480, fps: 30}
    sensor_ids: {thumb: biotip-thumb, index: biotip-index, middle: biotip-middle}
    biotip_calibration_dir: null  # null: biotip/ beside the motor calibration (<calibration_dir>/<id>.json)
    biotip_calibration_files: {}
    camera_timeout_ms: 200.0
    max_missed_frames: 15
    min_valid_fraction: 0.5
    bus_retries: 2
    check_hardware_errors: true
teleop:
  type: gex_kinesthetic
  world_id: gx11
dataset:
  repo_id: local/dextac_real_30ml
  single_task: Grasp the 30 mL syringe and push its plunger to the stop
  fps: 30
  episode_time_s: 20
  reset_time_s: 15
  num_episodes: 10
  push_to_hub: false
  video: true
play_sounds: false
