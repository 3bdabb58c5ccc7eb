# MAPPO-style PPO (sb3_gaxnet.ps_ppo.MAPPO, beyond the paper): PS-PPO's shared actor on each UAV's own
# observation, with a critic that reads the observation and the global state (make_ps_ppo_env(with_state=True)).
# Like ppo.yml these values are meant for make_ps_ppo_env, whose entries are single agents.
#
# NOT TUNED: ppo.yml's values (SB3's PPO defaults sized for 20-slot episodes); zoo_configs/mappo_tuned.yml
# holds the configuration tuned on seeds 0 to 2.
UAVURLLC-v0:
  n_timesteps: !!float 4e5
  policy: 'StateCriticPolicy'
  n_envs: 8
  n_steps: 80
  batch_size: 256
  n_epochs: 10
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.01
  vf_coef: 0.5
  max_grad_norm: 0.5
  env_kwargs:
    time_feature: false  # the paper's observation
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))"
