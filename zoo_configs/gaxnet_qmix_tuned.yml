# gaxnet_qmix: TUNED on seeds 0, 1, 2, reported on held-out seeds. The Optuna study 'gaxnet' of docs/results/tuning/v2
# (trial 13; 2000 episodes per seed and trial; python -m sb3_gaxnet.tune --learner gaxnet --report wrote
# docs/results/tuning/v2/gaxnet/zoo.yml), plus a separation term in the shaping potential (env_kwargs
# shaping_separation: 5.0) and advantage learning (advantage_coef: 0.2), chosen by 5 000-episode runs on the
# tuning seeds (docs/results/probes/README.md): trial 13 alone 25.7, 26.1, 25.1; with the separation term
# 26.5, 26.8, 25.5 (held-out 25.7 [25.3, 26.3], 0.28 collisions); with both 26.3 on seed 2 (0.19 collisions
# against 0.49). The first recommendation (v1 trial 1; held-out 24.4 [23.6, 24.7]) scored 23.4, 25.7, 24.7.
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
  advantage_coef: 0.2
  prioritized_replay: false
  env_kwargs:
    time_feature: true
    shaping_separation: 5.0
  policy_kwargs: dict(hidden_dim=64, attention_dim=32, sr_mode='vector', share_parameters=True,
    dueling=False)
