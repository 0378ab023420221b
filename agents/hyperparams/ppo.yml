# PPO hyperparameters keyed by env id, in rl-zoo3's format: train.py reads this file, and so
# does the zoo as it is:
#   python -m rl_zoo3.train --algo ppo --env Aerobat/PitchHold-v1 --gym-packages aerobat_gym \
#       -conf agents/hyperparams/ppo.yml --eval-freq 50000 --eval-episodes 8 --num-threads 1
# Keys other than the SB3 PPO arguments (the zoo knows them all):
#   n_envs        robots stepped in one batch (train.py: one batched simulator, both cores)
#   n_timesteps   default training budget (environment steps, summed over the batch)
#   normalize     VecNormalize settings as the zoo writes them, "dict(norm_obs=True, ...)"
#   env_kwargs    passed to gymnasium.make(env_id, **env_kwargs)
#   frame_stack   N: the policy sees its last N normalized observations (VecFrameStack outside
#                 VecNormalize, as the zoo wraps them); absent or 1: none, as in every block here
# policy_kwargs is Python text as in the zoo's own files: "dict(net_arch=..., log_std_init=...,
# activation_fn=nn.Tanh)". The zoo evaluates that text; train.py parses it and runs nothing:
# it accepts dict(...), lists, numbers, true/false and nn.Tanh, nn.ReLU or nn.ELU only.
#
# train.py's own settings are under `train.py:` below. The zoo reads only the block of the env
# id it trains, so it never sees them; it takes them as its flags --eval-freq, --eval-episodes
# and --num-threads instead (the command above).
defaults: &defaults
  policy: MlpPolicy
  n_envs: 16
  n_timesteps: 1000000
  n_steps: 256
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: 3.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0, activation_fn=nn.Tanh)"
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"

# train.py only, for every task (a mapping under an env id here overrides them for that task):
#   eval_freq     environment steps between evaluations; eval_episodes per evaluation
#   torch_threads torch's intra-op threads (the batch's own threads need the cores)
#   train_env_kwargs  env arguments for the training robots only, on top of env_kwargs (the
#                 training evaluations and evaluate.py fly env_kwargs alone: the task as judged)
train.py:
  eval_freq: 50000
  eval_episodes: 8
  torch_threads: 1
  # The v2 agents train on noisy sensors and randomized robots, at settings the held-out
  # physics table (agents/evaluation/robustness.py) does not use: sensor noise 1.5x
  # SensorNoise() (evaluated at 1x), masses nominal (evaluated x U(0.9, 1.1)), FDC bandwidth
  # x U(0.8, 1) (evaluated x 0.7), a mean wind (evaluated at 1 m/s); springs, dampers and
  # aerodynamic coefficients as DomainRandomization's defaults (docs/agents_v2.md).
  # The mean wind is U(0, 0.5) m/s except on PitchHold-v2 and AttitudeHold-v2, U(0, 0.8):
  # trained at 0.5 both failed the 1 m/s condition. At 0.8 PitchHold-v2 passes every
  # condition in 600k steps; AttitudeHold-v2 needs 2M steps (its 0.8 m/s curve still rose at
  # 1M), and then beats its 0.5 m/s agents on every condition but the slow FDCs (both pass
  # that one). PitchTrack-v2 trained at 0.8 came out worse and keeps 0.5 (docs/agents_v2.md,
  # "A stronger training wind")
  Aerobat/GustRejection-v2:
    train_env_kwargs: &robust
      sensor_noise: &training_noise
        attitude: 0.02617993877991494  # 1.5 deg
        omega: 0.075  # rad/s
        velocity: 0.075  # m/s
        crank: 0.02617993877991494  # 1.5 deg
        fdc: 3.0e-5  # m
      domain_randomization:
        mass_scale: [1.0, 1.0]
        spring_scale: [0.9, 1.1]
        damper_scale: [0.8, 1.2]
        aero_scale: [0.9, 1.1]
        fdc_bandwidth_scale: [0.8, 1.0]
        wind_speed: [0.0, 0.5]
  Aerobat/PitchHold-v2:
    train_env_kwargs: &robust_wind08
      sensor_noise: *training_noise
      domain_randomization:
        mass_scale: [1.0, 1.0]
        spring_scale: [0.9, 1.1]
        damper_scale: [0.8, 1.2]
        aero_scale: [0.9, 1.1]
        fdc_bandwidth_scale: [0.8, 1.0]
        wind_speed: [0.0, 0.8]
  Aerobat/PitchTrack-v2:
    train_env_kwargs: *robust
  Aerobat/AttitudeHold-v2:
    train_env_kwargs: *robust_wind08

# PitchHold: the best trial of the Optuna study (trial 5 of pitchhold-200k, docs/agents.md,
# "Hyperparameter search"), adopted after a 3-seed, 1M-step repeat on the current model beat
# the defaults above on every seed (docs/agents.md, "Training")
Aerobat/PitchHold-v1:
  <<: *defaults
  n_steps: 128
  batch_size: 256
  n_epochs: 9
  gae_lambda: 0.9749999358231067
  learning_rate: 0.0005632959559207648
  ent_coef: 0.0007732975432348746
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5381518127721943, activation_fn=nn.Tanh)"

Aerobat/PitchTrack-v1:
  <<: *defaults

Aerobat/GustRejection-v1:
  <<: *defaults

Aerobat/AttitudeHold-v1:
  <<: *defaults
  n_timesteps: 2000000

# v2 (the robot as built, starting in flight). PitchHold-v2: the best trial (5) of its own
# Optuna study, pitchhold-v2-200k (12 trials of 200k steps; docs/agents.md, "v2"), which is
# PitchHold-v1's tuned block again. The other v2 tasks start from it (the anchor below) and
# take their own study's best where that beats it. The pitch tasks train 600k steps a seed
# (their clean-sensor curves flattened near 250k), GustRejection and AttitudeHold 1M (still
# rising at 500k; docs/agents_v2.md), each on the train.py block's noise and randomization.
Aerobat/PitchHold-v2: &v2
  <<: *defaults
  n_timesteps: 600000
  n_steps: 128
  batch_size: 256
  n_epochs: 9
  gae_lambda: 0.9749999358231067
  learning_rate: 0.0005632959559207648
  ent_coef: 0.0007732975432348746
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5381518127721943, activation_fn=nn.Tanh)"

Aerobat/PitchTrack-v2:
  <<: *v2
  n_timesteps: 600000

# GustRejection-v2: the best trial (5) of its own study, gustrejection-v2-200k (10 trials of
# 200k steps; last evaluation -182, next best -400): a slower learner (learning rate 6.7e-5,
# 19 epochs, gamma 0.995) still improving at 200k
Aerobat/GustRejection-v2:
  <<: *v2
  n_timesteps: 1000000
  n_epochs: 19
  gamma: 0.995
  gae_lambda: 0.9027306636027326
  learning_rate: 6.730576670514285e-05
  ent_coef: 6.878125535512197e-05
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.1776951261782598, activation_fn=nn.Tanh)"

# AttitudeHold-v2: the best trial (2) of its own study, attitudehold-v2-200k (6 trials of 200k
# steps; last evaluation -2528, next best -3421; every trial far from the baseline's return at
# 200k): learning rate 5.3e-5, 16 epochs, gamma 0.995. 2M steps: the shipped seeds trained 1M
# and were resumed for 1M more (train.py --resume RUN --timesteps 1000000)
Aerobat/AttitudeHold-v2:
  <<: *v2
  n_timesteps: 2000000
  n_epochs: 16
  gamma: 0.995
  gae_lambda: 0.9189344304966457
  learning_rate: 5.289517987346848e-05
  ent_coef: 5.936873372035229e-08
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.3691432981516323, activation_fn=nn.Tanh)"
