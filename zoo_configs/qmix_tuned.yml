# qmix: TUNED on seeds 0, 1, 2 by the second Optuna study 'qmix' of docs/results/tuning/v2 (trial 9; 2000 episodes
# per seed and trial; 14 finished trials, the size of GAXNet's second study), reported on held-out seeds. Written by
# python -m sb3_gaxnet.tune --learner qmix --report --seeds 3 --episodes 2000 --out docs/results/tuning/v2. The first
# study's best (docs/results/tuning/qmix, trial 2: held-out 19.9 [19.0, 22.0]) is in the git history.
UAVURLLC-v0:
  n_timesteps: 100000.0
  policy: RNNPolicy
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
  batch_size: 64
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
  policy_kwargs: dict(hidden_dim=64, last_action=True, share_parameters=False, dueling=True)

# MPESimpleSpread-v4 and LBF: NOT TUNED for these tasks: the constructor defaults (docs/algorithm.rst, "Defaults"),
# one rule for every task, so these entries name only the budget and the policy. On LBF's tuning seed 0 QMIX ends at
# 0.96 with it (docs/results/diagnosis/README.md, "The scale without the longer exploration"); the held-out seeds:
# docs/results/defaults/.
MPESimpleSpread-v4:
  n_timesteps: !!float 2e5
  policy: RNNPolicy

LBF-Foraging-8x8-2p-2f-coop-v3:
  n_timesteps: !!float 1e6
  policy: RNNPolicy
