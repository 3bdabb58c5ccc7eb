# GAXNetQMIX (sb3_gaxnet.GAXNetQMIX), RL Zoo format, keyed by env id.
# Units: buffer_size and batch_size count episodes, target_update_interval counts episodes,
# n_timesteps counts joint env steps (20 per episode), so 100 000 steps = 5 000 episodes.
#
# UAVURLLC-v0: the paper's Table I (NOT TUNED): 5 000 training iterations of one episode, batch 64
# episodes, lr 8e-4, J1 = 64, J2 = 32, epsilon 0.3 annealed over the first 1 000 episodes (to 0.05);
# what the paper leaves open follows docs/algorithm.rst: gamma 0.99, hard target copy every 200 episodes,
# Adam, a buffer of 5 000 episodes, one-step targets.
# The constructors' defaults are the recommended rule (docs/algorithm.rst, "Defaults"), so these entries pin
# every setting where it differs: uniform replay, no per-agent TD loss, no reward shaping, a single output head
# (dueling=False) and no time input (time_feature: false).
UAVURLLC-v0: &paper
  n_timesteps: !!float 1e5
  policy: 'GAXNetPolicy'
  n_envs: 1
  learning_rate: !!float 8e-4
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
  policy_kwargs: "dict(hidden_dim=64, attention_dim=32, sr_mode='vector', dueling=False)"

# Variants beyond the paper (same settings, same budget).
UAVURLLCRandomInit-v0: *paper
UAVURLLC6-v0: *paper
UAVURLLC8-v0: *paper

# MPE cooperative navigation (sb3_gaxnet.mpe, the mpe extra), NOT TUNED: the learning rule of QMIX's entry
# (qmix.yml, EPyMARL's MPE settings with TD(0.6)), with GAXNet's attention over the other agents' relative
# positions, read from each agent's own observation, and shared parameters with agent ids.
MPESimpleSpread-v4: &cooperative
  n_timesteps: !!float 2e5
  policy: 'GAXNetPolicy'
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
  policy_kwargs: "dict(hidden_dim=64, attention_dim=32, sr_mode='vector', share_parameters=True, dueling=False)"

# Level-Based Foraging (sb3_gaxnet.lbf, the lbf extra), NOT TUNED and NOT BENCHMARKED: the MPE entry's settings.
LBF-Foraging-8x8-2p-2f-coop-v3: *cooperative
