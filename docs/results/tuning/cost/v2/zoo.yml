# gaxnet_qmix: TUNED on seeds 0, 1, 2 by the Optuna study 'gaxnet_cost_time' (trial 0; 5000 episodes per seed and trial), reported
# on held-out seeds. Written by python -m sb3_gaxnet.tune --learner gaxnet --env UAVURLLC-v0 --space cost --objective time-to-target --report.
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
  gradient_steps: 16
  gamma: 0.99
  td_lambda: 0.5
  tau: 1.0
  target_update_interval: 100
  learning_rate: lin_0.0020857392134670644
  batch_size: 16
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.05
  exploration_fraction: 0.05
  reward_transforms:
    potential_shaping: 1.0
  agent_td_coef: 1.0
  replay_buffer_class: PrioritizedEpisodeReplayBuffer
  replay_buffer_kwargs:
    alpha: 0.6
    beta: 0.4
  env_kwargs:
    time_feature: true
    shaping_separation: 5.0
  policy_kwargs: dict(hidden_dim=64, attention_dim=32, sr_mode='vector', share_parameters=False,
    dueling=True)
