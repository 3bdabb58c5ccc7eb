# gaxnet_qmix: TUNED on seeds 0, 1, 2 by the Optuna study 'gaxnet' (trial 4; 2000 episodes per seed and trial), reported
# on held-out seeds. Written by python -m sb3_gaxnet.tune --learner gaxnet --report.
UAVURLLC-v0:
  n_timesteps: 100000.0
  policy: GAXNetPolicy
  n_envs: 16
  buffer_size: 5000
  learning_starts: 0
  train_freq:
  - 1
  - episode
  max_grad_norm: 10
  mixer: qmix
  gradient_steps: 16
  gamma: 0.95
  td_lambda: 0.5
  tau: 0.01
  target_update_interval: 1
  learning_rate: 0.0005586363968843069
  batch_size: 128
  exploration_initial_eps: 0.3
  exploration_final_eps: 0.05
  exploration_fraction: 0.05
  shaping_coef: 1.0
  prioritized_replay: false
  env_kwargs:
    time_feature: true
  policy_kwargs: dict(hidden_dim=64, attention_dim=32, sr_mode='vector', share_parameters=True)
