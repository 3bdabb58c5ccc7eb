# gaxnet_qmix: TUNED on seeds 0, 1, 2 by the Optuna study 'gaxnet' (trial 1; 2000 episodes per seed and trial), reported
# on held-out seeds. Written by python -m sb3_gaxnet.tune --learner gaxnet --report.
UAVURLLC-v0:
  n_timesteps: 100000.0
  policy: GAXNetPolicy
  n_envs: 8
  buffer_size: 5000
  learning_starts: 0
  train_freq:
  - 1
  - episode
  max_grad_norm: 10
  mixer: qmix
  gradient_steps: 8
  gamma: 1.0
  td_lambda: 0.8
  tau: 1.0
  target_update_interval: 50
  learning_rate: 0.002
  batch_size: 64
  exploration_initial_eps: 0.3
  exploration_final_eps: 0.05
  exploration_fraction: 0.2
  shaping_coef: 0.0
  prioritized_replay: false
  env_kwargs:
    time_feature: true
  policy_kwargs: dict(hidden_dim=64, attention_dim=32, sr_mode='vector', share_parameters=False,
    dueling=False)
