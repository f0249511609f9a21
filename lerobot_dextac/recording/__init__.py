"""Recording demonstrations into LeRobot datasets (the engine the demos CLI, the benches and the experiments
call), above the robot, the teleoperator and the dataset tools."""
