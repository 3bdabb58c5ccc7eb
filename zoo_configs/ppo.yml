# Parameter-sharing PPO (PS-PPO, sb3_gaxnet.ps_ppo): one shared MlpPolicy over the per-agent Box(22)
# observations of uav_urllc_v0, built with sb3_gaxnet.ps_ppo.make_ps_ppo_env (SuperSuit). The Zoo's own
# env builder would give the joint Dict env of the id, so these values are meant for make_ps_ppo_env.
#
# NOT TUNED: SB3's PPO defaults, with n_steps/batch_size sized for 20-slot episodes and 32 agent
# entries, and a small entropy bonus (values in the range of the RL Zoo's PPO entries for short
# episodic tasks). Checked by one run only, not by a search: the full budget below, seed 0 (94 s on one
# CPU thread) gave a team return of 8.3 +/- 2.6 over 40 evaluation episodes (deterministic, joint env
# seeds 1000..1007; 8.2 sampling actions), against 1.9 for the same seed's untrained policy sampling actions
# (6.6 taking its most likely ones), about 2 for the uniform random policy and 27 for the greedy chase.
# So it learns, but stays far below the scripted chase: tune before drawing conclusions from PS-PPO.
# What holds it back is the paper's observation, not these values: with env_kwargs time_feature: true the same
# file ended at 25.4 on seed 0 (docs/results/probes/README.md, "PS-PPO's paper column and the time input").
UAVURLLC-v0:
  # Budget of the paper: 5 000 episodes x 20 slots = 100 000 joint env steps. Each of the N = 4 agents is
  # one SB3 env entry, so SB3's num_timesteps counts agent-steps: 4 x 100 000 = 400 000.
  n_timesteps: !!float 4e5
  policy: 'MlpPolicy'
  # copies of the parallel env (make_ps_ppo_env's n_envs): 8 copies x 4 agents = 32 SB3 env entries
  n_envs: 8
  # 80 = 4 episodes of 20 slots per entry: 2 560 agent-steps (640 joint slots) per rollout, 156 rollouts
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
