study: attitudehold-v2-200k
storage: sqlite:////work/main/runs/Aerobat_AttitudeHold-v2/attitudehold-v2-200k/study.db
spec:
  env_id: Aerobat/AttitudeHold-v2
  format: aerobat_gym.sweep.v1
  hyperparams:
    batch_size: 256
    clip_range: 0.2
    ent_coef: 0.0007732975432348746
    env_kwargs: {}
    eval_episodes: 8
    eval_freq: 50000
    gae_lambda: 0.9749999358231067
    gamma: 0.99
    learning_rate: 0.0005632959559207648
    max_grad_norm: 0.5
    n_envs: 16
    n_epochs: 9
    n_steps: 128
    n_timesteps: 200000
    normalize:
      clip_obs: 10.0
      norm_obs: true
      norm_reward: true
    policy: MlpPolicy
    policy_kwargs:
      activation_fn: tanh
      log_std_init: -0.5381518127721943
      net_arch:
        pi:
        - 128
        - 128
        vf:
        - 128
        - 128
    torch_threads: 1
    vf_coef: 0.5
  kind: search
  seed: 0
  space:
    params:
      batch_size:
        choices:
        - 256
        - 512
        - 1024
        - 2048
        type: categorical
      ent_coef:
        high: 0.01
        log: true
        low: 1.0e-08
        step: null
        type: float
      gae_lambda:
        high: 0.99
        log: false
        low: 0.9
        step: null
        type: float
      gamma:
        choices:
        - 0.98
        - 0.99
        - 0.995
        type: categorical
      learning_rate:
        high: 0.001
        log: true
        low: 5.0e-05
        step: null
        type: float
      n_epochs:
        high: 20
        log: false
        low: 5
        step: null
        type: int
      n_steps:
        choices:
        - 128
        - 256
        - 512
        type: categorical
      policy_kwargs.log_std_init:
        high: 0.0
        log: false
        low: -2.0
        step: null
        type: float
      policy_kwargs.net_arch:
        choices:
          128x128:
            pi:
            - 128
            - 128
            vf:
            - 128
            - 128
          64x64:
            pi:
            - 64
            - 64
            vf:
            - 64
            - 64
        type: categorical
    pruner:
      n_startup_trials: 4
      n_warmup_steps: 100000
      name: MedianPruner
    sampler:
      n_startup_trials: 4
      name: TPESampler
  timesteps: 200000
