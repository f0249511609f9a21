"""``lerobot-dextac-rollout``: run a trained policy on the GX11 hand (simulated by default) through the
tactile controller, episode by episode, and optionally record what happened.

Stock ``lerobot-rollout`` routes only ``.pos``/``.vel`` features to and from the policy; with the plugin
installed (``lerobot_compat/rollout.py``) its base and episodic strategies run dextac_act with all 20 channels
too, but RTC and DAgger are refused there, and it knows no sim seeds or outcomes. This script uses LeRobot's own pieces
instead (robot and policy factories, the policy's saved processors, ``predict_action``,
``build_dataset_frame``, ``make_robot_action``, ``LeRobotDataset``) and keeps all 20 action channels.

    lerobot-dextac-rollout --robot.type=gex_dextac --robot.mode=deployment \\
        --robot.controller.mode=force_cop --policy.path=outputs/train/.../pretrained_model \\
        --episodes=5 [--dataset.root=DIR --dataset.repo_id=local/dextac_rollout]

On the simulated hand each episode runs until its outcome is decided or 15 s have passed, then the
world moves to the next seed; the outcome table (F/P/S) is printed at the end and written to
``--output_json`` if given. On the real hand an episode lasts ``--episode_time_s``.

Loop rate: on the real hand every step is paced to the robot's 30 Hz with LeRobot's ``precise_sleep``
(``--real_time``, default on for the real backend, off in the simulation, whose clock is the step count);
a step that takes longer than its period is an overrun, logged and counted in the episode's record.
"""


import json
import logging
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs import parser
from lerobot.configs.policies import PreTrainedConfig
from lerobot.robots.config import RobotConfig

logger = logging.getLogger(__name__)


@dataclass
class RolloutDatasetConfig:
    root: str | None = None  # record the rollouts here (None: do not record)
    repo_id: str = "local/dextac_rollout"
    task: str = "Grasp the syringe and push its plunger to the stop"


@dataclass
class DextacRolloutConfig:
    robot: RobotConfig
    policy: PreTrainedConfig | None = None
    episodes: int = 1
    episode_time_s: float = 15.0
    device: str = "cpu"
    dataset: RolloutDatasetConfig = field(default_factory=RolloutDatasetConfig)
    output_json: str | None = None
    # Pace every step to the robot's fps (precise_sleep); None = on for the real backend, off in the sim.
    real_time: bool | None = None

    def __post_init__(self) -> None:
        policy_path = parser.get_path_arg("policy")
        if policy_path:
            overrides = parser.get_cli_overrides("policy") or []
            self.policy = PreTrainedConfig.from_pretrained(policy_path, cli_overrides=overrides)
            self.policy.pretrained_path = Path(policy_path)
        if self.policy is None:
            raise ValueError("lerobot-dextac-rollout needs --policy.path=DIR of a trained policy checkpoint")
        if self.episodes < 1:
            raise ValueError(f"--episodes must be >= 1, got {self.episodes}")
        if not self.episode_time_s > 0:
            raise ValueError(f"--episode_time_s must be > 0, got {self.episode_time_s}")
        if getattr(self.robot, "type", None) == "gex_dextac" and getattr(self.robot, "mode", None) != "deployment":
            raise ValueError("a policy drives the hand only in deployment mode: add --robot.mode=deployment")

    @classmethod
    def __get_path_fields__(cls) -> list[str]:
        return ["policy"]


class StepPacer:
    """Paces control steps to ``period_s`` (LeRobot's ``precise_sleep``) and counts the steps that overran it.
    ``clock`` and ``sleep`` are injectable, so the pacing is tested against a fake clock."""

    def __init__(self, period_s: float, clock=time.perf_counter, sleep=None):
        if sleep is None:
            from lerobot.utils.robot_utils import precise_sleep as sleep
        self.period_s, self.clock, self.sleep = float(period_s), clock, sleep
        self.overruns, self.worst_s, self._t_step = 0, 0.0, None

    def start_step(self) -> None:
        self._t_step = self.clock()

    def end_step(self) -> float:
        """Wait out the rest of the period; returns how long the step itself took (s)."""
        took = self.clock() - self._t_step
        self.worst_s = max(self.worst_s, took)
        if took > self.period_s:
            self.overruns += 1
        else:
            self.sleep(self.period_s - took)
        return took


def run(cfg: DextacRolloutConfig) -> list[dict]:
    import torch
    from lerobot.common.control_utils import predict_action
    from lerobot.policies.factory import get_policy_class, make_pre_post_processors
    from lerobot.policies.utils import make_robot_action
    from lerobot.robots import make_robot_from_config
    from lerobot.utils.feature_utils import build_dataset_frame, hw_to_dataset_features

    policy_cls = get_policy_class(cfg.policy.type)
    policy = policy_cls.from_pretrained(str(cfg.policy.pretrained_path), config=cfg.policy)
    policy.to(cfg.device).eval()
    preprocessor, postprocessor = make_pre_post_processors(
        cfg.policy, pretrained_path=str(cfg.policy.pretrained_path),
        preprocessor_overrides={"device_processor": {"device": cfg.device}},
    )
    robot = make_robot_from_config(cfg.robot)
    features = {
        **hw_to_dataset_features(robot.action_features, "action"),
        **hw_to_dataset_features(robot.observation_features, "observation", use_video=False),
    }
    dataset = None
    if cfg.dataset.root:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        dataset = LeRobotDataset.create(cfg.dataset.repo_id, cfg.robot.fps if hasattr(cfg.robot, "fps") else 30,
                                        features=features, root=cfg.dataset.root, robot_type=robot.name,
                                        use_videos=False)
    device = torch.device(cfg.device)
    _warm_up(policy, features, device, preprocessor, postprocessor, cfg.dataset.task, robot.name)
    outcomes: list[dict] = []
    robot.connect()
    try:
        sim = getattr(robot.backend, "sim", None)
        fps = getattr(cfg.robot, "fps", 30)
        real_time = cfg.real_time if cfg.real_time is not None else getattr(cfg.robot, "backend", "sim") == "real"
        period_s = 1.0 / fps
        for episode in range(cfg.episodes):
            policy.reset()
            preprocessor.reset()
            postprocessor.reset()
            pacer, t_episode = StepPacer(period_s), time.perf_counter()
            for _ in range(int(cfg.episode_time_s * fps)):
                pacer.start_step()
                obs = robot.get_observation()
                obs_frame = build_dataset_frame(features, obs, prefix="observation")
                action = predict_action(obs_frame, policy, device, preprocessor, postprocessor,
                                        use_amp=False, task=cfg.dataset.task, robot_type=robot.name)
                sent = robot.send_action(make_robot_action(action, features))
                if dataset is not None:
                    dataset.add_frame({**obs_frame, **build_dataset_frame(features, sent, prefix="action"),
                                       "task": cfg.dataset.task})
                if sim is not None and robot.backend.demo_finished():
                    break
                if real_time:
                    before = pacer.overruns
                    took = pacer.end_step()
                    if pacer.overruns > before and (pacer.overruns == 1 or pacer.overruns % 30 == 0):
                        logger.warning("episode %d: control step took %.1f ms, over the %.1f ms period "
                                       "(%d overruns so far)", episode, took * 1e3, period_s * 1e3, pacer.overruns)
            record = {"episode": episode, "real_time": real_time, "wall_s": round(time.perf_counter() - t_episode, 3)}
            if real_time:
                record.update(overruns=pacer.overruns, worst_step_ms=round(pacer.worst_s * 1e3, 2))
            if sim is not None:
                record.update(seed=robot.backend.seed, **sim.monitor.result().to_dict())
                robot.backend.next_demo()
            outcomes.append(record)
            logger.info("episode %d: %s", episode, record.get("outcome", "done"))
            if dataset is not None:
                dataset.save_episode()
    finally:
        robot.disconnect()
        if dataset is not None:
            dataset.finalize()
    return outcomes


def _warm_up(policy, features: dict, device, preprocessor, postprocessor, task: str, robot_type: str) -> None:
    """One prediction on a blank observation before the hand is connected: the first call may build
    and compile the policy's inference path (dextac_act: tens of seconds), which must not happen
    inside the control loop."""
    import numpy as np
    from lerobot.common.control_utils import predict_action

    blank = {
        key: np.zeros(ft["shape"], dtype=np.uint8 if ft["dtype"] in ("image", "video") else np.float32)
        for key, ft in features.items()
        if key.startswith("observation.")
    }
    predict_action(blank, policy, device, preprocessor, postprocessor, use_amp=False, task=task,
                   robot_type=robot_type)
    policy.reset()
    preprocessor.reset()
    postprocessor.reset()


@parser.wrap()
def rollout(cfg: DextacRolloutConfig) -> list[dict]:
    from lerobot.utils.utils import init_logging

    init_logging()
    outcomes = run(cfg)
    counts = Counter(o.get("outcome") for o in outcomes)
    n = len(outcomes)
    print(f"F/P/S = {counts['failure']}/{counts['partial']}/{counts['success']}   "
          f"success rate {100.0 * counts['success'] / n:.1f} % over {n} episodes")
    if cfg.output_json:
        Path(cfg.output_json).write_text(json.dumps(outcomes, indent=1))
    return outcomes


def main() -> None:
    import lerobot_dextac  # noqa: F401  (registers gex_dextac and the policies)

    rollout()


if __name__ == "__main__":
    main()
