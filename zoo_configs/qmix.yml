# QMIX (sb3_gaxnet.QMIX: GAXNetQMIX with the RNNPolicy agent of PyMARL), RL Zoo format, keyed by env id.
# Units: buffer_size and batch_size count episodes, target_update_interval counts episodes,
# n_timesteps counts joint env steps (20 per episode), so 100 000 steps = 5 000 episodes.
#
# UAVURLLC-v0: the paper's Table I (NOT TUNED): 5 000 training iterations of one episode, batch 64
# episodes, lr 1e-4 (Table I gives QMIX its own rate), a 64-unit GRU agent, epsilon 0.3 annealed over the first 1 000 episodes (to 0.05);
# what the paper leaves open follows docs/algorithm.rst: gamma 0.99, hard target copy every 200 episodes,
# Adam, a buffer of 5 000 episodes, one-step targets.
# The constructors' defaults are the recommended rule (docs/algorithm.rst, "Defaults"), so these entries pin
# every setting where it differs: uniform replay, no per-agent TD loss, no reward shaping, a single output head
# (dueling=False) and no time input (time_feature: false).
UAVURLLC-v0: &paper
  n_timesteps: !!float 1e5
  policy: 'RNNPolicy'
  n_envs: 1
  learning_rate: !!float 1e-4
  buffer_size: 5000
  batch_size: 64
  learning_starts: 0
  gamma: 0.99
  train_freq: [1, "episode"]
  gradient_steps: 1
  target_update_interval: 200
  tau: 1.0
  exploration_initial_eps: 0.3
  exploration_final_eps: 0.05
  exploration_fraction: 0.2
  max_grad_norm: 10
  mixer: 'qmix'
  td_lambda: 0.0
  replay_buffer_class: EpisodeReplayBuffer
  agent_td_coef: 0.0
  reward_transforms: null
  env_kwargs:
    time_feature: false
  policy_kwargs: "dict(hidden_dim=64, last_action=True, dueling=False)"

# Variants beyond the paper (same settings, same budget).
UAVURLLCRandomInit-v0: *paper
UAVURLLC6-v0: *paper
UAVURLLC8-v0: *paper

# MPE cooperative navigation (sb3_gaxnet.mpe, the mpe extra): 3 agents, 25 steps, 200 000 joint steps =
# 8 000 episodes. NOT TUNED: EPyMARL's QMIX settings for MPE where they fit this package (batch 32 episodes,
# lr 5e-4, hard target copy every 200 episodes, epsilon 1.0 -> 0.05 over the first 50 000 steps, a 64-unit
# GRU with shared parameters and agent ids, gamma 0.99), with pymarl2's TD(lambda = 0.6) targets and 8
# environments of 4 updates per round (0.5 updates per episode). VDN in python -m sb3_gaxnet.reproduce.cooperative
# is this entry with mixer: vdn; GAXNet's entry (gaxnet_qmix.yml) has the same learning rule.
MPESimpleSpread-v4: &cooperative
  n_timesteps: !!float 2e5
  policy: 'RNNPolicy'
  n_envs: 8
  learning_rate: !!float 5e-4
  buffer_size: 5000
  batch_size: 32
  learning_starts: 0
  gamma: 0.99
  train_freq: [1, "episode"]
  gradient_steps: 4
  target_update_interval: 200
  tau: 1.0
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.05
  exploration_fraction: 0.25
  max_grad_norm: 10
  mixer: 'qmix'
  td_lambda: 0.6
  replay_buffer_class: EpisodeReplayBuffer
  agent_td_coef: 0.0
  reward_transforms: null
  env_kwargs:
    time_feature: false
  policy_kwargs: "dict(hidden_dim=64, share_parameters=True, last_action=True, dueling=False)"

# Level-Based Foraging (sb3_gaxnet.lbf, the lbf extra), NOT TUNED and NOT BENCHMARKED: the MPE entry's settings.
LBF-Foraging-8x8-2p-2f-coop-v3: *cooperative
