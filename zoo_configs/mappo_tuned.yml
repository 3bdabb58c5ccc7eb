# mappo: MAPPO-style PPO TUNED on seeds 0, 1, 2 by the Optuna study 'mappo' (trial 1; 2000 episodes per seed and trial), reported
# on held-out seeds. Written by python -m sb3_gaxnet.tune --learner mappo --report.
# Same study size as the value learners' (5 trials of 3 seeds x 2 000 episodes); the search space is
# sb3_gaxnet.tune.sample_ppo_hyperparams. Meant for sb3_gaxnet.ps_ppo.make_ps_ppo_env(with_state=True).
UAVURLLC-v0:
  n_timesteps: 400000.0
  policy: StateCriticPolicy
  n_envs: 8
  n_steps: 80
  batch_size: 512
  n_epochs: 10
  learning_rate: 0.0006466422717414558
  gamma: 0.95
  gae_lambda: 0.98
  clip_range: 0.3
  ent_coef: 0.03
  vf_coef: 1.0
  max_grad_norm: 0.5
  normalize: false
  env_kwargs:
    time_feature: true
  policy_kwargs: 'dict(net_arch={''pi'': [64, 64], ''vf'': [64, 64]})'
