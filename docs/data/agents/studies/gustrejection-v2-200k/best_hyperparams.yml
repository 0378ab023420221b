# Best trial 5 of study gustrejection-v2-200k (value -182.07), in agents/hyperparams/ppo.yml's format:
#   train.py --hyperparams best_hyperparams.yml --env Aerobat/GustRejection-v2
Aerobat/GustRejection-v2:
  eval_freq: 50000
  eval_episodes: 8
  torch_threads: 1
  policy: MlpPolicy
  n_envs: 16
  n_timesteps: 200000
  n_steps: 128
  batch_size: 256
  n_epochs: 19
  gamma: 0.995
  gae_lambda: 0.9027306636027326
  learning_rate: 6.730576670514285e-05
  clip_range: 0.2
  ent_coef: 6.878125535512197e-05
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi:
      - 128
      - 128
      vf:
      - 128
      - 128
    log_std_init: -1.1776951261782598
    activation_fn: tanh
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
  env_kwargs: {}
