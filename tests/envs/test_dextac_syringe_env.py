"""The dextac_syringe eval env: the dataset contract, determinism, info, outcome records, bad inputs."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from env_test_sizes import HW
from lerobot.configs import FeatureType
from lerobot.envs.configs import EnvConfig
from lerobot.envs.utils import env_to_policy_features, preprocess_observation
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_dextac.envs.configs import GYM_ID, SIZES_ML, START_MODES, DextacSyringeEnvConfig
from lerobot_dextac.features import ACTION_KEYS, CAMERAS, FINGERS, STATE_KEYS


def _small_cfg(**kw):
    return DextacSyringeEnvConfig(**{"observation_height": HW[0], "observation_width": HW[1],
                                     "tactile_height": HW[0], "tactile_width": HW[1], **kw})


# ------------------------------------------------------------------------------------------ config
def test_registered_with_lerobot():
    import gymnasium as gym

    assert EnvConfig.get_choice_class("dextac_syringe") is DextacSyringeEnvConfig
    assert GYM_ID in gym.registry
    # LeRobot's generic make path (gym_id, and package_name to import when the id is missing) names it.
    cfg = DextacSyringeEnvConfig()
    assert cfg.gym_id == GYM_ID and cfg.gym_id in gym.registry
    import importlib

    importlib.import_module(cfg.package_name)


def test_config_import_is_cheap():
    """Plugin discovery imports the config on every LeRobot CLI call: no MuJoCo / Pinocchio then."""
    code = ("import sys, lerobot_dextac.envs.configs; "
            "print(sorted(m for m in ('mujoco', 'pinocchio') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300).stdout
    assert out.strip() == "[]"


def test_light_constants_match_the_modules_they_mirror():
    from lerobot_dextac.sim.syringe import SIZES_ML as sizes
    from lerobot_dextac.sim.world import START_MODES as starts

    assert START_MODES == starts and SIZES_ML == sizes


def test_policy_features_equal_the_dataset_contract():
    from lerobot_dextac.datasets.schema import dataset_features

    cfg = DextacSyringeEnvConfig(observation_height=48, observation_width=64, tactile_height=40, tactile_width=56)
    pf = env_to_policy_features(cfg)
    ds = dataset_features(fixed_camera_hw=(48, 64), tactile_hw=(40, 56), markers=False)
    obs_keys = [k for k in ds if k.startswith("observation.")]
    assert [k for k in pf if k != ACTION] == obs_keys  # same keys, same order
    for k in obs_keys:
        if pf[k].type is FeatureType.VISUAL:
            h, w, c = ds[k]["shape"]
            assert pf[k].shape == (c, h, w), k
        else:
            assert pf[k].shape == tuple(ds[k]["shape"]) == (len(STATE_KEYS),)
    assert ds[OBS_STATE]["names"] == list(STATE_KEYS)
    assert pf[ACTION].shape == tuple(ds[ACTION]["shape"]) == (len(ACTION_KEYS),)
    assert ds[ACTION]["names"] == list(ACTION_KEYS)


@pytest.mark.parametrize(
    "kw,match",
    [
        (
            {"controller": "impedance"},
            r"unknown tactile controller mode 'impedance'; allowed: position, force, force_cop",
        ),
        ({"syringe_ml": 45}, r"unknown syringe size\(s\) \[45\] mL; allowed: \[20, 30, 50, 60\]"),
        ({"syringe_ml": [30, 30]}, "lists a size twice"),
        ({"start": "half"}, "unknown start 'half'"),
        ({"tactile_height": 4}, r"tactile_height/width must be \(height, width\) integers in \[8, 2048\]"),
        ({"fps": 50}, "fps must be 30"),
    ],
)
def test_bad_config_is_a_clear_error(kw, match):
    with pytest.raises(ValueError, match=match):
        DextacSyringeEnvConfig(**kw)


def test_pose_range_is_an_env_setting_that_reaches_the_sim():
    import draccus

    from lerobot_dextac.envs.dextac_syringe_env import DextacSyringeEnv
    from lerobot_dextac.sim.syringe import SyringePoseRange

    cfg = draccus.parse(DextacSyringeEnvConfig, args=["--pose_range.lateral_mm=8", "--pose_range.roll_deg=0"])
    assert cfg.pose_range == SyringePoseRange(lateral_mm=8.0, roll_deg=0.0)
    with pytest.raises(ValueError, match="pose_range.normal_mm must be in"):
        DextacSyringeEnvConfig(pose_range=SyringePoseRange(normal_mm=20.0))
    env = DextacSyringeEnv(**{**cfg.env_kwargs(30), "fixed_camera_hw": (16, 16), "tactile_hw": (16, 16)})
    try:
        env.reset(seed=1000)
        assert env.sim.config.pose_range == cfg.pose_range
    finally:
        env.close()


def test_draccus_parses_one_size_or_a_list():
    import draccus

    assert draccus.parse(DextacSyringeEnvConfig, args=["--syringe_ml=50"]).syringe_sizes == [50]
    assert draccus.parse(DextacSyringeEnvConfig, args=["--syringe_ml=[30,60]"]).syringe_sizes == [30, 60]


def test_one_task_per_size_and_lazy_sims(tmp_path):
    envs = _small_cfg(syringe_ml=[30, 50], outcome_dir=str(tmp_path)).create_envs(n_envs=2, use_async_envs=False)
    assert list(envs) == ["dextac_syringe_30ml", "dextac_syringe_50ml"]
    vec = envs["dextac_syringe_50ml"][0]
    assert vec.num_envs == 2
    assert vec.call("_max_episode_steps") == (450, 450)
    assert vec.call("syringe_ml") == (50, 50)
    assert all(e.unwrapped.sim is None for e in vec.envs)  # MuJoCo not built before the first reset
    for group in envs.values():
        group[0].close()


# ----------------------------------------------------------------------------------- observations
def test_observation_is_the_dataset_contract(make_env):
    env = make_env()
    obs, info = env.reset(seed=3)
    assert list(obs) == ["pixels", "agent_pos"]
    assert list(obs["pixels"]) == list(CAMERAS)
    for img in obs["pixels"].values():
        assert img.shape == (*HW, 3) and img.dtype == np.uint8
    assert obs["agent_pos"].shape == (20,) and obs["agent_pos"].dtype == np.float32
    assert env.observation_space.contains(obs)
    # agent_pos is [joints rad, forces N, CoPs mm] in STATE_KEYS order, read from the sim.
    tips = env.sim.tactile()
    np.testing.assert_allclose(obs["agent_pos"][:11], env.sim.joint_positions(), atol=1e-6)
    np.testing.assert_allclose(obs["agent_pos"][11:14], [tips[f].force_n for f in FINGERS], atol=1e-5)
    np.testing.assert_allclose(obs["agent_pos"][14:], np.concatenate([tips[f].cop_mm for f in FINGERS]), atol=1e-5)
    # LeRobot's converter turns it into the dataset's keys.
    batch = preprocess_observation(
        {"pixels": {k: v[None] for k, v in obs["pixels"].items()}, "agent_pos": obs["agent_pos"][None]}
    )
    assert sorted(batch) == sorted([OBS_STATE] + [f"observation.images.{c}" for c in CAMERAS])
    assert env.render().shape == (480, 640, 3)  # the videos' size, not the policy's input size
    assert env.metadata["render_fps"] == 30
    assert set(info) >= {"is_success", "outcome", "reason", "plunger_fraction", "force_error_n", "cop_error_mm"}
    assert info["is_success"] is False and info["outcome"] == ""


def test_deterministic_per_seed(make_env, demo):
    def run(seed):
        env = make_env(controller="force_cop")
        obs, _ = env.reset(seed=seed)
        states, frames = [obs["agent_pos"]], [obs["pixels"]["fixed_rgb"]]
        for a in demo.actions[:25]:
            obs, *_ = env.step(a)
            states.append(obs["agent_pos"])
            frames.append(obs["pixels"]["fixed_rgb"])
        return np.array(states), np.array(frames), env.sim.pose

    s1, f1, p1 = run(5)
    s2, f2, p2 = run(5)
    _, f3, p3 = run(6)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(f1, f2)
    np.testing.assert_array_equal(p1.origin_m, p2.origin_m)
    # Another seed, another syringe pose (the hand has not reached it yet: the camera shows it).
    assert not np.allclose(p1.origin_m, p3.origin_m)
    assert not np.array_equal(f1, f3)


def test_unseeded_resets_count_up_from_the_config_seed(make_env):
    env = make_env(seed=7)
    env.reset()
    assert env.seed_used == 7
    env.reset()
    assert env.seed_used == 8
    env.reset(seed=100)
    env.reset()
    assert env.seed_used == 101


# ------------------------------------------------------------------------------ episodes and info
@pytest.mark.parametrize("mode", ["position", "force_cop"])
def test_episode_equals_replay_and_info_carries_outcome(make_env, demo, tmp_path, mode):
    """The env drives the hand exactly like replay_episode (the same helper), and its last info, reward
    and outcome record report that episode's outcome."""
    from lerobot_dextac.rollouts.episodes import replay_episode
    from lerobot_dextac.sim.world import SimConfig

    seed = 4
    ref = replay_episode(SimConfig(syringe_ml=30, seed=seed, render_images=False), demo.actions, mode).outcome
    env = make_env(controller=mode, outcome_dir=str(tmp_path))
    env.reset(seed=seed)
    ended, t, rewards = False, 0, []
    while not ended:
        obs, reward, terminated, truncated, info = env.step(demo.actions[min(t, len(demo.actions) - 1)])
        ended = terminated or truncated
        assert truncated == (t + 1 == env._max_episode_steps and not terminated)  # time limit = truncation
        rewards.append(reward)
        if not ended:
            assert info["is_success"] is False and info["outcome"] == ""
        t += 1
    assert info["outcome"] == ref.outcome and info["reason"] == ref.reason
    assert info["plunger_fraction"] == pytest.approx(ref.plunger_fraction, abs=1e-3)
    assert info["is_success"] == (ref.outcome == "success")
    # The outcome is the last step's reward (1 / 0.5 / 0), every earlier step's is 0.
    assert rewards[-1] == {"success": 1.0, "partial": 0.5, "failure": 0.0}[ref.outcome] and not any(rewards[:-1])
    assert info["force_error_n"].shape == (3,) and info["cop_error_mm"].shape == (3,)
    lines = [json.loads(x) for f in tmp_path.glob("*.jsonl") for x in f.read_text().splitlines()]
    assert len(lines) == 1
    rec = lines[0]
    assert (rec["seed"], rec["syringe_ml"], rec["controller"], rec["outcome"]) == (seed, 30, mode, ref.outcome)
    assert rec["n_steps"] == t and set(rec["mean_force_error_n"]) == set(FINGERS)
    with pytest.raises(RuntimeError, match="episode has ended"):
        env.step(demo.actions[0])


def test_episode_is_truncated_at_its_time_limit_and_recorded(make_env, demo, tmp_path):
    env = make_env(episode_steps=5, outcome_dir=str(tmp_path))
    env.reset(seed=1)
    ends = [env.step(demo.actions[0])[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]  # time limit: truncated, not terminated
    (rec,) = [json.loads(x) for f in tmp_path.glob("*.jsonl") for x in f.read_text().splitlines()]
    assert rec["seed"] == 1 and rec["n_steps"] == 5 and rec["outcome"] == "failure"


@pytest.mark.parametrize("length_s", [2.0, 5.0, 10.0])
def test_every_episode_length_gives_its_step_limit_and_a_record(length_s, tmp_path):
    """gym.make takes ``max_episode_steps`` for its own TimeLimit wrapper, which used to end every
    episode that was not 15 s long before the env could write its record."""
    from lerobot_dextac.envs.configs import DextacSyringeEnvConfig

    cfg = DextacSyringeEnvConfig(
        episode_length_s=length_s,
        outcome_dir=str(tmp_path),
        observation_height=HW[0],
        observation_width=HW[1],
        tactile_height=HW[0],
        tactile_width=HW[1],
    )
    vec = cfg.create_envs(1)["dextac_syringe_30ml"][0]
    try:
        assert vec.call("_max_episode_steps") == (int(length_s * 30),)
        wrappers, env = [], vec.envs[0]
        while hasattr(env, "env"):
            wrappers.append(type(env).__name__)
            env = env.env
        assert "TimeLimit" not in wrappers  # the env itself keeps the time (and writes the record)
        if length_s == 2.0:  # one episode run to its limit: 60 steps, one record
            vec.reset(seed=[1000])
            for _ in range(60):
                _, _, term, trunc, _ = vec.step(np.zeros((1, 20), np.float32))
            assert trunc[0] and not term[0]
            (rec,) = [json.loads(x) for f in tmp_path.glob("*.jsonl") for x in f.read_text().splitlines()]
            assert rec["n_steps"] == 60 and rec["seed"] == 1000
    finally:
        vec.close()


# ----------------------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize("shape", [(11,), (1, 20), (21,)])
def test_wrong_action_shape_is_a_clear_error(make_env, shape):
    env = make_env()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action of shape \(20,\) in ACTION_KEYS order"):
        env.step(np.zeros(shape))


def test_step_before_reset(make_env):
    with pytest.raises(RuntimeError, match="reset"):
        make_env().step(np.zeros(20))


def test_config_rejects_an_unknown_push_direction():
    from lerobot_dextac.controller.config_tactile_controller import TactileControllerConfig

    with pytest.raises(ValueError, match="unknown cop_force_direction 'sideways'.*sensor_z"):
        _small_cfg(controller=TactileControllerConfig(cop_force_direction="sideways"))
    with pytest.raises(ValueError, match="unknown cop_force_direction 'sideways'.*sensor_z"):
        _small_cfg(cop_force_direction="sideways")  # the deprecated flag is checked the same way


def test_the_controller_is_embedded_as_on_the_robot_and_reaches_the_env():
    import draccus

    from lerobot_dextac.envs.dextac_syringe_env import DextacSyringeEnv

    args = ["--controller.mode=force", "--controller.cop_gain=2", "--controller.cop_force_direction=contact_normal"]
    cfg = draccus.parse(DextacSyringeEnvConfig, args=args)
    assert (cfg.controller.mode, cfg.controller.cop_gain, cfg.controller.cop_force_direction) == (
        "force", 2.0, "contact_normal")
    env = DextacSyringeEnv(**{**cfg.env_kwargs(30), "fixed_camera_hw": (16, 16), "tactile_hw": (16, 16)})
    try:
        env.reset(seed=1000)
        assert env.controller.config is cfg.controller and env.controller_mode == "force"
    finally:
        env.close()
    exact = draccus.parse(DextacSyringeEnvConfig, args=["--controller.finger_kp_scale=null"])
    assert exact.controller.finger_kp_scale is None and cfg.controller.finger_kp_scale is not None


@pytest.mark.parametrize(
    "old,new",
    [
        (["--controller=force"], ["--controller.mode=force"]),
        (["--controller=position", "--cop_force_direction=contact_normal"],
         ["--controller.mode=position", "--controller.cop_force_direction=contact_normal"]),
        (["--estimated_stiffness=false"], ["--controller.finger_kp_scale=null"]),
    ],
)
def test_the_old_controller_flags_still_work_with_a_deprecation_warning(old, new, caplog):
    import draccus

    with pytest.warns(DeprecationWarning, match="deprecated and goes in the next release; use --env.controller"):
        got = draccus.parse(DextacSyringeEnvConfig, args=old)
    assert "deprecated" in caplog.text  # logged too: Python hides DeprecationWarning outside __main__
    assert got == draccus.parse(DextacSyringeEnvConfig, args=new)


def test_env_rejects_unknown_mode_directly():
    from lerobot_dextac.envs.dextac_syringe_env import DextacSyringeEnv

    with pytest.raises(ValueError, match="unknown tactile controller mode 'pid'"):
        DextacSyringeEnv(controller="pid")


@pytest.mark.parametrize("bad", ["nan_all", "nan_force", "out_of_reach"])
def test_bad_actions_never_command_outside_the_joint_limits(make_env, demo, bad):
    env = make_env(controller="force_cop")
    env.reset(seed=2)
    for t in range(15):
        a = demo.actions[min(t + 40, len(demo.actions) - 1)].copy()
        if bad == "nan_all":
            a[:] = np.nan
        elif bad == "nan_force":
            a[11:] = np.nan
        else:
            a[:11] = 50.0 * np.sign(np.arange(11) % 2 - 0.5)  # ±50 rad: far outside every joint's range
        obs, _, _, _, info = env.step(a)
        ctrl = env.sim.data.ctrl[env.sim._act]
        assert np.all(np.isfinite(ctrl))
        assert np.all(ctrl >= env.sim.lower - 1e-9) and np.all(ctrl <= env.sim.upper + 1e-9)
        assert np.all(np.isfinite(obs["agent_pos"][:11]))
    if bad.startswith("nan"):
        assert info["fallback"]  # the fallback is reported, not silent


def test_eval_video_frames_show_force_and_cop(make_env, demo):
    """lerobot-eval's video frames: the fixed camera at render size with the tactile panels drawn on it;
    the panel's force bar grows with the measured force."""
    env = make_env(controller="force_cop", render_hw=(240, 320))
    env.reset(seed=0)
    first = env.render()
    assert first.shape == (240, 320, 3) and first.dtype == np.uint8
    raw = env.sim.render_view((240, 320))
    panel = (slice(0, 60), slice(0, 100))
    assert np.abs(first[panel].astype(int) - raw[panel]).mean() > 10  # something is drawn over the camera
    assert np.array_equal(first[-40:-30, 200:], raw[-40:-30, 200:])  # and the rest is the camera
    for a in demo.actions[:110]:
        env.step(np.asarray(a))
    assert env._tips[0][0] > 0.5  # the thumb presses now
    later = env.render()
    green = (later[..., 1] > 180) & (later[..., 0] < 120) & (later[..., 2] < 120)
    green_before = (first[..., 1] > 180) & (first[..., 0] < 120) & (first[..., 2] < 120)
    assert green[:60].sum() > green_before[:60].sum()  # measured-force bars (green) have grown


def test_render_size_is_checked():
    from lerobot_dextac.envs.configs import DextacSyringeEnvConfig
    from lerobot_dextac.envs.dextac_syringe_env import DextacSyringeEnv

    with pytest.raises(ValueError, match="480x640"):
        DextacSyringeEnvConfig(render_height=720)
    with pytest.raises(ValueError, match="480x640"):
        DextacSyringeEnv(render_hw=(960, 1280))


def test_pose_offset_and_press_friction_reach_the_sim_and_every_record(tmp_path):
    """The robustness suite's two env settings: the offset moves the syringe (not physics: same version), the
    friction is other physics (its own version); both stated in the outcome record."""
    import json

    import draccus

    from lerobot_dextac.envs.dextac_syringe_env import DextacSyringeEnv
    from lerobot_dextac.sim.syringe import SyringePoseOffset

    cfg = draccus.parse(DextacSyringeEnvConfig, args=["--pose_offset.lateral_mm=6", "--press_friction=0.5",
                                                      "--episode_length_s=0.1", f"--outcome_dir={tmp_path}"])
    assert cfg.pose_offset == SyringePoseOffset(lateral_mm=6.0) and cfg.press_friction == 0.5
    with pytest.raises(ValueError, match=r"press_friction must be a friction coefficient in \[0.05, 2.0\], got 3"):
        DextacSyringeEnvConfig(press_friction=3)
    with pytest.raises(ValueError, match="pose_offset.roll_deg must be in"):
        DextacSyringeEnvConfig(pose_offset=SyringePoseOffset(roll_deg=40.0))
    records = {}
    for name, kw in (("moved", cfg.env_kwargs(30, str(tmp_path / "moved"))),
                     ("nominal", DextacSyringeEnvConfig(episode_length_s=0.1).env_kwargs(30, str(tmp_path / "nom")))):
        env = DextacSyringeEnv(**{**kw, "fixed_camera_hw": (16, 16), "tactile_hw": (16, 16)})
        try:
            env.reset(seed=1000)
            if name == "moved":
                assert env.sim.config.thumb_rest_friction == 0.5
                assert env.sim.config.pose_offset == cfg.pose_offset
            for _ in range(3):
                *_, terminated, truncated, _ = env.step(env.action_space.sample() * 0)
                if terminated or truncated:
                    break
        finally:
            env.close()
        files = list((tmp_path / ("moved" if name == "moved" else "nom")).glob("*.jsonl"))
        records[name] = json.loads(files[0].read_text().splitlines()[0])
    assert records["moved"]["pose_offset"] == {"lateral_mm": 6.0, "normal_mm": 0.0, "axial_mm": 0.0, "roll_deg": 0.0}
    assert records["moved"]["press_friction"] == 0.5 and records["nominal"]["press_friction"] == 0.7
    assert records["moved"]["physics_version"] != records["nominal"]["physics_version"]
    assert set(records["nominal"]["lost_contact"]) == {"thumb", "index", "middle"}
