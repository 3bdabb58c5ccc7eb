# gaxnet_qmix: TUNED on seeds 0, 1, 2 by the Optuna study 'gaxnet' (trial 13; 2000 episodes per seed and trial), reported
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
  mixer: vdn
  gradient_steps: 8
  gamma: 1.0
  td_lambda: 0.0
  tau: 1.0
  target_update_interval: 200
  learning_rate: 0.0024904137840501403
  batch_size: 128
  exploration_initial_eps: 0.3
  exploration_final_eps: 0.05
  exploration_fraction: 0.4
  shaping_coef: 3.0
  prioritized_replay: false
  env_kwargs:
    time_feature: true
  policy_kwargs: dict(hidden_dim=64, attention_dim=32, sr_mode='vector', share_parameters=True,
    dueling=False)
