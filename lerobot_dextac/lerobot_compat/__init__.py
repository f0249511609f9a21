"""Every place the plugin reaches past LeRobot's public API (LeRobot 0.6.1), with the upstream change that
would remove it, one module per domain (datasets, envs, recording, policies, motors; the column-first chunk
query is :mod:`.delta_query`). Nothing else in the package patches, walks into or imports private LeRobot
names; each function checks the layout it was written for and falls back (or says so) when LeRobot moves on.

| reach | why | upstream change that removes it |
|---|---|---|
| :func:`install_fast_chunk_queries`: replaces ``DatasetReader._query_hf_dataset`` when a ``dextac_act`` policy is built (``--policy.fast_chunk_queries=false`` keeps LeRobot's); keys it cannot serve go to LeRobot's method | ``hf_dataset[key][indices]`` (a ``datasets`` 4.x ``Column``) formats whole rows, so an ACT chunk decodes the marker clouds of 100 frames: training on a DexTac video dataset runs at 0.2x (3.7 s of data loading per batch of 8), with PNG images 37 s per batch; column-first 1 ms per chunk | select the queried column first (``hf_dataset.select_columns([key])[indices]``) in ``_query_hf_dataset`` (or make ``datasets``' ``Column.__getitem__`` format one column) |
| :func:`eval_output_dir`: reads ``cfg.output_dir`` of ``lerobot_eval.eval_main`` up the call stack | envs get no run folder for their per-episode outcome records (only a fallback: ``--env.outcome_dir`` and ``$DEXTAC_OUTCOME_DIR`` come first) | pass ``output_dir`` to ``EnvConfig.create_envs`` / ``make_env`` |
| :func:`lazy_async_vector_env`: imports ``lerobot.envs.utils._LazyAsyncVectorEnv`` | our ``create_envs`` must build the same lazy forkserver vector env LeRobot's own envs get | export it (or a ``make_vector_env(fns, async_)`` helper) from ``lerobot.envs.utils`` |
| :func:`listen_for_episode_announcements`: matches lerobot-record's ``"Recording episode N"`` log line | a simulated teaching session must start the next demonstration when lerobot-record starts an episode; the robot is told nothing else. If the line is never seen, a session that has held a finished demonstration for 20 s warns once, naming `--teleop.hold_frames` / `--teleop.new_demo_after_pause_s` | an episode-start hook on ``Robot`` / ``Teleoperator`` (e.g. ``on_episode_start(index)``) called by ``record_loop`` |
| :func:`replace_action_stats`: writes ``dataset_meta.stats["action"]`` from the policy constructor | lerobot-train normalises the action with the dataset's absolute-joint stats; ``dextac_act`` predicts [Δq, F, CoP] and needs their stats on every path (train, fine-tune, eval) | let a policy declare the stats of its targets (a ``PreTrainedPolicy.target_stats(dataset_meta)`` hook used by ``make_pre_post_processors``) |
| :func:`.policies.policy_config_from_cli` (by the robot's and the env's configs, where their controller mode is ``from_policy``): reads ``--policy.path`` from the command line with ``lerobot.configs.parser.get_path_arg`` and that checkpoint's ``config.json`` | lerobot-eval, lerobot-record and lerobot-rollout build the env or the robot apart from the policy (``make_env`` and ``make_robot_from_config`` take no policy config), so a checkpoint cannot say which controller mode it was trained for | pass the policy config to ``EnvConfig.create_envs`` / ``make_env`` and to the robot factory (or a ``configure_for_policy(policy_cfg)`` hook on ``EnvConfig`` and ``RobotConfig``) |
| :func:`set_port_baudrate`, :func:`release_port_lock`: ``port_handler.baudrate`` and ``is_using`` of the Dynamixel SDK | the SDK opens the port at the handler's stored rate, and a transfer that raised leaves its lock set, so a torque-off after a failure would be refused | a ``baudrate`` argument to ``DynamixelMotorsBus.connect`` and a lock reset on error in ``MotorsBus`` |
| :func:`aggregate_datasets`: LeRobot's ``aggregate_datasets`` with ``aggregate_data`` told the data holds images | for a dataset without PNG images (video, the demos' default) LeRobot copies the data files through pandas, which cannot write the (415, 3) marker-cloud arrays (``ArrowTypeError``); its image path reads and writes them through ``datasets`` with the features schema. (``convert_image_to_video_dataset`` has the same pandas round trip) | use the ``datasets`` read/write with ``hf_features`` for every dataset in ``aggregate_data`` (and in ``dataset_tools._copy_data_without_images``) |
| :func:`fix_episode_meta_locations` (run by :func:`aggregate_datasets` on its result) | LeRobot's ``aggregate_metadata`` writes ``meta/episodes/{chunk,file}_index`` before it knows which file the rows land in; after merging sources with one metadata file per episode the indices name missing files and a second aggregation fails | set both columns from the chunk/file ``append_or_create_parquet_file`` returns |
| :func:`fast_episode_writes` (around ``lerobot-dextac-demos``' writing): ``load_episodes`` of ``dataset_metadata``/``dataset_writer`` reads only the columns it keeps, and ``embed_images`` of ``dataset_writer`` embeds a whole episode in one call | ``load_episodes`` loads every ``stats/*`` column through ``datasets`` and then drops them: building the ``Features`` of about 200 per-element stats columns of the marker clouds is 1.3 s of every ``LeRobotDataset.resume``. ``embed_images`` maps ``embed_table_storage`` row by row, which rebuilds the ``Features`` of the whole schema per frame (about 10 ms), with or without images. Same tables, same files | ``load_nested_dataset(..., columns=...)`` from ``load_episodes``; ``map(embed_table_storage, batched=True)`` (or skip it when the features hold no image) |
| :func:`counting_quantile_stats` (installed by ``fast_episode_writes``): a subclass of ``compute_stats.RunningQuantileStats`` that sets its private running state from uint8 value counts and re-bins its histograms vectorised | the streaming encoder updates one per camera with every frame: 3 ms of numpy per 96x128 image, 23 ms of CPU per DexTac frame (7 cameras), twice the AV1 encoding; the Python loop over 5000 bins per re-binning. The same stats, bit for bit | count uint8 pixels per value in ``RunningQuantileStats.update`` (``np.bincount``) and vectorise ``_adjust_histograms`` |
| :func:`blocking_streaming_encoder` (built by ``LeRobotDataset._build_streaming_encoder`` within ``fast_episode_writes``): ``StreamingVideoEncoder.feed_frame`` puts into its private per-camera queue without a timeout | LeRobot drops a frame that waits 0.1 s for a full encoder queue and only logs it: every later frame of that video then sits one step early against the data. A simulation can wait for its encoder | a ``drop_frames_when_behind: bool`` (``encoder_queue_timeout_s``) option of ``StreamingVideoEncoder`` / ``LeRobotDataset.create`` |
| :func:`install_record_array_features` (at plugin import, and by the ``gex_dextac`` config and robot when lerobot-record is loaded): wraps ``aggregate_pipeline_dataset_features``, ``combine_feature_dicts``, ``build_dataset_frame``, ``VideoEncodingManager`` and ``log_visualization_data`` in ``lerobot.scripts.lerobot_record`` only: a robot feature whose value is a dataset feature spec (``{dtype, shape, names}``) becomes ``observation.<key>`` and its value goes into the frame; :func:`on_record_dataset` listeners (the robot) see the created or resumed dataset before the first episode (to write/check ``meta/dextac_biotip.json``); ``--display_data`` leaves out the specs other than named 1-D vectors (the robot draws its clouds as 3-D points). Other robots' features and other scripts are unchanged | ``hw_to_dataset_features`` takes every tuple for a camera and drops other values, ``build_dataset_frame`` fills only 1-D float32 vectors and images, ``combine_feature_dicts`` fails on a 1-D array with ``names: None``, record tells the robot nothing about the dataset, and the live display draws any 2-D array as an image and a 1-D one as a series per element (a (415, 3) cloud as a grey 415x3 picture, a marker mask as 415 series): the three (415, 3) marker clouds could only be joined in afterwards (``lerobot-dextac-add-markers``), and a filled dataset then failed ``--resume=true``'s feature check | let ``Robot.observation_features`` declare array features (a spec dict, or a typed ``ArrayFeature(dtype, shape, names)``) that ``hw_to_dataset_features`` passes through and ``build_dataset_frame`` copies; treat a 1-D feature without names as an array in ``combine_feature_dicts``; an ``on_dataset(dataset)`` hook on ``Robot`` called by lerobot-record after create/resume; ``log_rerun_data`` drawing only H×W×C arrays as images and skipping other arrays it cannot draw |
| :func:`add_views_to_live_display`: reads ``log_rerun_data.blueprint`` | ``--display_data`` lays out the images and scalars it logs and nothing else; the robot's 3-D marker clouds need their views added to that layout | a hook for a robot to contribute rerun views (or ``log_rerun_data`` accepting extra views) |
| :func:`.rollout.install_rollout_support` (run at plugin import when ``lerobot.rollout`` is loaded, and by the robot's and dextac_act's config): wraps ``build_rollout_context`` in ``lerobot.rollout``, ``lerobot.rollout.context`` and ``lerobot.scripts.lerobot_rollout``; a run on ``gex_dextac`` or with ``dextac_act`` gets robot-side pipelines whose ``transform_features`` (:class:`.rollout.DextacRobotFeaturesStep`) give back the robot's own features, a sync engine built (``create_inference_engine``) for the robot's 20 action keys, and an initial pose with F_d 0 / no-contact C_d, and LeRobot's "action_feature_names length (20) != dataset action dim (11)" warning (about the names before they are restored) is filtered from ``lerobot.rollout.context``'s logger while it builds; other runs go to LeRobot's unchanged | ``build_rollout_context`` keeps only scalar features named ``*.pos``/``*.vel`` (plus cameras) for ``observation.state``, the action names and ``initial_position``: the force and CoP inputs and the F_d/C_d targets of dextac_act would be dropped | route every scalar feature the policy's ``input_features``/``output_features`` need (or a ``Robot.policy_features`` hook), instead of the name-suffix filter |
| :func:`.rollout.with_chunk_anchored_relative_step` (while LeRobot builds a DexTac rollout, ``lerobot.rollout.context.make_pre_post_processors`` is wrapped): the loaded preprocessor's ``RelativeActionsProcessorStep`` paired with a ``DextacAbsoluteJointActionsStep`` is handed over seen through :class:`.rollout.ChunkAnchoredRelativeActions` (same step inside, same actions, saves as the same registry name) | ``build_rollout_context`` refuses any enabled ``RelativeActionsProcessorStep`` under sync inference, because LeRobot's absolute step re-anchors every tick; ours anchors per chunk (chunk ids), which is what the refusal asks for | let the absolute step say it anchors per chunk (e.g. ``AbsoluteActionsProcessorStep.anchors_per_chunk``) and refuse only pairs that do not, or serve a postprocessed chunk FIFO from ``predict_action_chunk`` in ``SyncInferenceEngine`` (its own TODO) |
| :func:`.rollout.check_supported`: ``--inference.type=rtc`` and ``--strategy.type=dagger`` with ``gex_dextac``/``dextac_act`` are refused (``DextacRolloutRefused``, naming ``lerobot-dextac-rollout``) before anything loads | RTC guides a flow-matching denoiser (ACT has none) and its engine routes only ``*.pos``/``*.vel``; DAgger tells the robot nothing when a correction starts or ends, so the hand cannot be made backdrivable for a kinesthetic takeover | for RTC: the feature routing above (ACT itself stays sync); for DAgger: ``on_intervention_start()`` / ``on_intervention_end()`` hooks on ``Robot`` called by the DAgger strategy at its phase transitions |
"""

from __future__ import annotations

from lerobot_dextac.lerobot_compat.datasets import (
    aggregate_datasets,
    blocking_streaming_encoder,
    counting_quantile_stats,
    fast_episode_writes,
    fix_episode_meta_locations,
    install_fast_chunk_queries,
)
from lerobot_dextac.lerobot_compat.envs import eval_output_dir, lazy_async_vector_env
from lerobot_dextac.lerobot_compat.motors import release_port_lock, set_port_baudrate
from lerobot_dextac.lerobot_compat.policies import adapt_lerobot_for_dextac_act, replace_action_stats
from lerobot_dextac.lerobot_compat.recording import (
    add_views_to_live_display,
    install_record_array_features,
    listen_for_episode_announcements,
    on_record_dataset,
    stop_listening_for_episode_announcements,
)

__all__ = [
    "adapt_lerobot_for_dextac_act",
    "add_views_to_live_display",
    "aggregate_datasets",
    "fix_episode_meta_locations",
    "blocking_streaming_encoder",
    "counting_quantile_stats",
    "eval_output_dir",
    "fast_episode_writes",
    "install_fast_chunk_queries",
    "install_record_array_features",
    "lazy_async_vector_env",
    "listen_for_episode_announcements",
    "on_record_dataset",
    "release_port_lock",
    "replace_action_stats",
    "set_port_baudrate",
    "stop_listening_for_episode_announcements",
]
