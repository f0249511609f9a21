import lerobot_dextac  # noqa: F401  (LeRobot plugin discovery imports this module)
