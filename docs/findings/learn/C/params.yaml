# One section per stage, mapped one-to-one onto that stage's frozen config dataclass
# (stages/<stage>.py: CONFIG_CLASS); unknown keys are an error. Defaults follow the paper.

synth:                              # the embedded default: simulated sessions (data/raw/sim)
  tasks: [bread_pad, bread_platform, mango_bowl, capybara_ppad, press_mouse, push_cube] # the mechanism-study set + two non-pick-place tasks per side
  episodes: 40                      # sessions per task
  scene: green_table                # a scene name, or mixed (each robot episode / human mount draws one)
  seed: 0
  width: 320                        # ZED2 HD720
  height: 180
  anchor_noise_mm: 3.0              # calibration anchor placement noise (per axis, in the table plane)
  takes_per_mount: 5                # human takes sharing one headset mount + calibration session
  calibration_frames: 10
  abandon_share: 0.0                # share of takes the operator abandons
  distractor_share: 0.0             # null: the scene's own clutter
  jpeg_quality: 90
  operators: 4                      # simulated operators, one per human mount group (drawn)
  hand_length_m: 0.1815             # their hand length: N(mean, sd) clipped to +-2 sd, per (seed, operator);
  hand_length_sd_m: 0.0121          # adult anthropometry (motiontrans/human/hand.py cites the source)
  robot_demos: {}                   # {human task: n}: robot demos of human tasks (few-shot finetuning data)
  robot_episodes: null              # sessions per robot task (null: episodes); the learn preset's policy needs ~40 a task
  workers: 2                        # recording processes, a task each (the files are the same bytes with any count)
  robot_correction_share: 0.5       # robot demos with corrections: this share of a robot task's episodes shift each
  robot_correction_sigma_m: 0.02    # free-motion move's end by N(0, sigma) per table axis, the next move corrects it

calibrate:                          # VR headset -> camera (ChArUco + anchor block)
  min_frames: 3                     # board must be found in at least this many frames
  min_corners: 6                    # ChArUco corners per frame for a pose
  max_frame_reprojection_error_px: 2.0
  max_reprojection_error_px: 1.0    # pass/fail limits
  outlier_translation_mm: 10.0
  outlier_rotation_deg: 2.0
  max_spread_mm: 5.0
  max_spread_deg: 1.0
  aggregation: median               # median | mean | joint
  use_head_pose: true               # compensate head motion between frames
  max_head_pose_gap_s: 0.1

ingest:
  hand: right
  max_gap_frames: 3                 # tracking dropouts up to 3 headset samples are interpolated
  max_timestamp_gap_s: 0.5          # a larger gap rejects the episode
  static_start_threshold_m: 0.005   # trim the start until the wrist has moved 5 mm
  min_frames: 8

retarget:
  method:
    name: vector                    # vector | dexpilot | position
    scaling: 1.1
    huber_delta: 0.02
    regularization: 0.004           # towards the previous frame
    low_pass_alpha: 0.1             # reset at every episode
    open_at_rest_s: 0.3             # the operator's hand over the first 0.3 s is the robot's open hand (0: off);
                                    # without it a relaxed hand retargets to closure 0.43, never released (issue 25)
    dexpilot:
      project_dist: 0.03
      escape_dist: 0.05
      eta1: 0.0001
      eta2: 0.03
      thumb_pair_weight: 200.0
      finger_pair_weight: 400.0
  solver:
    schedule: parallel              # parallel (time-parallel Gauss-Newton) | sequential
    tolerance: 1.0e-08
    newton_switch: 0.3
    max_sweeps: 60
    max_newton: 12
    max_iterations: 100
    line_search: 8
    initial: mid
  reachability:
    enabled: true
    camera_eye: [0.05, 0.4, 0.43]   # nominal camera placement (robot base frame) for human data
    camera_target: [0.45, 0.4, 0.0]
    position_tolerance: 0.002
    rotation_tolerance: 0.0349
    max_iterations: 60
    restarts: 2
  alignment:                        # fixed human -> robot hand rotation (hand base frame, on the right)
    enabled: true                   # false: upstream's stabilised-frame rule as is (ablation)
    rotvec_deg: [0.44, 1.25, 11.32] # the avatar's estimate: python -m motiontrans.retarget.alignment
    placement: grasp_centre         # which hand point the fixed transform aligns: wrist (upstream) | grasp_centre
                                    # (the Inspire grasp centre on the operator's, scaled to their hand; with
                                    # the wrists aligned it sits 4.3 cm further along the fingers, issue 25)
    placement_share: 1.0            # share of that shift applied (grasp_centre only)
  allow_failed_calibration: false

prepare:
  fps: 10.0                         # policy rate
  human_slowdown: 2.25
  task_slowdown: {}                 # per-task override, e.g. {bread_bucket: 2.0}
  crop_width: 640                   # centre crop at the reference size, scaled with the raw size
  crop_height: 480
  crop_reference_width: 1280
  crop_reference_height: 720
  image_width: 224
  image_height: 224
  jpeg_quality: 90
  interpolation: area

chunking:                           # one policy sample's window, read by shards (stats) and loader
  proprio_horizon: 2                # T_P
  action_horizon: 16                # T_A
  action_start: 1                   # the first action is the pose at t + 1

shards:
  frames_per_shard: 4096

report:
  max_points: 20000
  dpi: 110

loader:                             # the training view (and, later, the training stage's loader)
  image_history: 1
  pose: relative                    # relative (paper) | absolute (ablation "w/ Abs Pose")
  normalizer: minmax                # minmax (reference code) | zscore (paper text) | identity
  normalize_rot6d: true             # rot6d min-max normalised too: the sampler's [-1, 1] clip then bounds orientation to the data's
  stats_scope: unified              # unified (paper) | per_embodiment (ablation "w/ ED-Norm")
  stats_source: shards              # shards | selection (recompute over the chosen episodes)
  tasks: []                         # train on these tasks only (empty: all)
  episodes_per_task: 0              # the first N selected episodes of each task (0: all)
  exclude_robot_tasks: []           # robot episodes of these tasks stay out (zero-shot); finetuning resets it
  embodiments: [human, robot]       # [human] / [robot]: human-only / robot-only
  cotrain_alpha: 0.5                # robot share a; null: |D_h| / (|D_h| + |D_r|)
  cotrain_weighting: episode_count  # episode_count (reference) | episode_spread | uniform
  validation_episodes_per_task: 1   # held out for train.validate_every: the last N of each task (a task keeps >= 1, and its shots)

policy:                             # the multi-task Diffusion Policy (small CPU preset; paper in README)
  encoder: keypoint_cnn             # keypoint_cnn (spatial-softmax keypoints) | small_cnn (global pool) | dinov2_small | dinov2_base
  pretrained_dir: null              # local DINOv2 weights folder (never downloaded); null: random init
  image_size: 64                    # encoder input, resized from the 224x224 shard images (paper: 224)
  crop_ratio: 0.95                  # random crop at train time, centre crop at inference
  image_features: 64
  cnn_channels: [32, 64, 64]        # stride-2 stages, the last at stride 1 for keypoint_cnn (64 -> 16x16 map)
  task_embedding_dim: 16
  proprio_hidden: 128
  proprio_layers: 4                 # 4-layer proprio MLP over T_P
  proprio_features: 64
  down_dims: [128, 256]             # U-Net widths (paper: [256, 512, 1024]); CPU: 2 wide levels learn faster than 3 narrow
  kernel_size: 5
  n_groups: 8
  step_embedding_dim: 32
  train_timesteps: 100              # DDPM steps at training
  inference_steps: 16               # DDIM steps in act(); measured on the learn policy's held-out chunks (clean-chunk
                                    # prediction): position error 15.08 mm at 16 steps, 15.04 at 8, 15.13 at 4
  beta_schedule: squaredcos_cap_v2
  clip_sample: true
  prediction: sample                # what the U-Net predicts: sample (the clean chunk) | epsilon (the noise, Diffusion Policy)
  keypoints: 32                     # keypoint_cnn: spatial-softmax keypoints (x, y each)

train:                              # AdamW + warmup/cosine, EMA; small CPU preset (paper: batch 1024, 300 epochs)
  steps: 6500
  batch_size: 64
  lr: 0.0005
  encoder_lr_scale: 1.0             # a pretrained encoder at lr x 0.1 (paper); a random init learns at lr
  weight_decay: 1.0e-06
  warmup_steps: 500
  min_lr_ratio: 0.0
  ema_decay: 0.999
  ema_power: 0.75
  color_jitter: 0.2
  seed: 0
  checkpoint_every: 500             # atomic resume checkpoint every K steps
  num_workers: 2                    # batch-building threads
  threads: 0                        # torch threads; 0: 1 when deterministic (parallel float sums vary)
  device: cpu                       # cpu | cuda | auto
  deterministic: true
  validate_every: 500               # open-loop validation on the held-out episodes every K steps + at the end (0: off)
  validation_samples: 64            # the same seeded subset of held-out samples every time
  grad_clip_norm: 1.0               # clip the gradient's global L2 norm (null: off); train/grad_norm logs it unclipped

finetune:                           # few-shot: the trained policy + N robot demos a task (paper: lr 1e-4, batch 256, 200 epochs)
  tasks: [bread_pad, mango_bowl]    # the embedded default has robot demos of its robot tasks only (2 each)
  shots: 2                          # robot demos per task (paper: 5 or 20)
  from_scratch: false               # true: the from-scratch baseline (random init, same run)
  steps: 60
  batch_size: 16
  lr: 0.0001
  warmup_steps: 6
  checkpoint_every: 30
  seed: 0


evaluate:                           # policy rollouts in simulation, on held-out arrangements
  policy: model                     # model | scripted | replay | labels | hold (the stages' --policy overrides it)
  tasks: [bread_pad, bread_platform, mango_bowl, capybara_ppad, press_mouse, push_cube]  # replay covers every human session
  arrangements: 10                  # per task (paper: 10)
  seed_set: 0                       # disjoint from every data seed by construction
  arrangement_source: seed_set      # seed_set (held-out arrangements) | recorded: the first `arrangements` robot
                                    # episodes a task in their own recorded scenes (what the policy trained on)
  scene: green_table                # mixed: each arrangement draws its scene as synth.scene: mixed does (where
                                    # the policy was trained); a scene name: that one for every arrangement
  width: 320                        # rendered camera frame (the policy's crop scales with it)
  height: 180
  time_limit_s: null                # null: time_limit_factor x the task's longest scripted demo
  time_limit_factor: 2.0
  ensemble: false                   # temporal ensembling (4 chunks, weights exp(-0.1 i))
  execute_steps: 8                  # of T_A = 16, then re-plan (paper)
  anchor: commanded                 # measured (paper) | commanded: the pose relative actions start from;
                                    # commanded: evaluate_labels (the dataset's own chunks) SR 1.00 on all 6
                                    # robot tasks (12/12 episodes), measured 0.33 (4/12): the servo's lag
  distractors: false                # no clutter props (the demo's data has each scene's clutter in 50-80 % of
                                    # its episodes); evaluate_generalization adds it (--distractors)
  workers: 1                        # rollout processes
  record: false                     # true: each rollout as a format-v1 robot recording (rendering every tick: 2-3 min more in make demo)
  policy_seed: 0
  transport: local                  # model: local (in this process) | server (through a policy server)
  server_url: null                  # transport server: ws://HOST:PORT; null: serve-policy on a free loopback port for the run
  on_unreachable: clamp             # clamp: a command out of reach goes to the nearest reachable pose, the rollout
                                    # goes on (rollouts.parquet unreachable_ticks) | stop: it ends (failure unreachable)
  max_rotation_speed_rad_s: 2.0     # safety box: wrist turn per second (scripted demos: at most 1.06 rad/s here); null: off
  max_rotation_from_reference_rad: 1.2  # safety box: from the episode's start orientation (scripted demos of these
                                    # tasks: at most 0.83 rad, close_laptop; pour/unplug tasks need null); null: off

export_lerobot:                     # the shards as a LeRobotDataset v3.0 folder (exports/dvc.yaml, not in plain dvc repro)
  images: jpeg                      # jpeg (the JPEG bytes as they are) | video (AV1 mp4 through PyAV)
  camera: zed_left                  # the image feature is observation.images.zed_left
  robot_type: franka_inspire
  chunks_size: 1000                 # LeRobot's defaults (datasets/utils.py)
  data_files_size_in_mb: 100
  video_files_size_in_mb: 200
  video_crf: 30
  video_gop: 2
