# The memory-policy comparison (docs/agents.md, "v2: a policy with memory"): ppo.yml's
# PitchHold-v2 block with the last 5 observations stacked (one wingbeat at 50 Hz control and
# 10 Hz flapping), everything else unchanged, so the stack is the only difference.
#   python train.py --env Aerobat/PitchHold-v2 --hyperparams agents/hyperparams/ppo_memory.yml \
#       --seed 0
defaults: &defaults
  policy: MlpPolicy
  n_envs: 16
  n_timesteps: 600000
  n_steps: 128
  batch_size: 256
  n_epochs: 9
  gamma: 0.99
  gae_lambda: 0.9749999358231067
  learning_rate: 0.0005632959559207648
  clip_range: 0.2
  ent_coef: 0.0007732975432348746
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-0.5381518127721943, activation_fn=nn.Tanh)"
  normalize: "dict(norm_obs=True, norm_reward=True, clip_obs=10.0)"
  frame_stack: 5

train.py:
  eval_freq: 50000
  eval_episodes: 8
  torch_threads: 1
  # the training robots' noise and randomization, as ppo.yml's
  Aerobat/PitchHold-v2:
    train_env_kwargs:
      sensor_noise:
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
  <<: *defaults
