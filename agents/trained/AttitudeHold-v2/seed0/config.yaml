env_id: Aerobat/AttitudeHold-v2
seed: 0
timesteps: 2002944
hyperparams:
  eval_freq: 50000
  eval_episodes: 8
  torch_threads: 1
  train_env_kwargs:
    sensor_noise:
      attitude: 0.02617993877991494
      omega: 0.075
      velocity: 0.075
      crank: 0.02617993877991494
      fdc: 3.0e-05
    domain_randomization:
      mass_scale:
      - 1.0
      - 1.0
      spring_scale:
      - 0.9
      - 1.1
      damper_scale:
      - 0.8
      - 1.2
      aero_scale:
      - 0.9
      - 1.1
      fdc_bandwidth_scale:
      - 0.8
      - 1.0
      wind_speed:
      - 0.0
      - 0.8
  policy: MlpPolicy
  n_envs: 16
  n_timesteps: 1000000
  n_steps: 128
  batch_size: 256
  n_epochs: 16
  gamma: 0.995
  gae_lambda: 0.9189344304966457
  learning_rate: 5.289517987346848e-05
  clip_range: 0.2
  ent_coef: 5.936873372035229e-08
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
    log_std_init: -1.3691432981516323
    activation_fn: tanh
  normalize:
    norm_obs: true
    norm_reward: true
    clip_obs: 10.0
  env_kwargs: {}
