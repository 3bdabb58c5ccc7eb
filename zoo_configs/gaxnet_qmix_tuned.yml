# gaxnet_qmix: TUNED on seeds 0, 1, 2, reported on held-out seeds. The learning rule of QMIX's second Optuna study
# (docs/results/tuning/v2/qmix, trial 9: zoo_configs/qmix_tuned.yml) with GAXNet's network (attention_dim 32,
# vector SRs, per-agent weights, dueling head), chosen by 5 000-episode runs on the tuning seeds
# (docs/results/probes/README.md, probe qrule): 27.0, 27.1 (collisions 0.04, 0.0). GAXNet's own second study
# (docs/results/tuning/v2/gaxnet, best trial 13, which never searched agent_td_coef or shaping_separation) gave the
# previous recommendations: trial 13 with a separation term and advantage learning (held-out 25.7 [25.1, 26.3],
# 0.27 collisions), and before it v1's trial 1 (24.4 [23.6, 24.7]); both are in the git history.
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
  policy_kwargs: dict(hidden_dim=64, attention_dim=32, sr_mode='vector', share_parameters=False, dueling=True)

# MPESimpleSpread-v4 and LBF: NOT TUNED for these tasks: the constructor defaults (docs/algorithm.rst, "Defaults"),
# one rule for every task, so these entries name only the budget and the policy. On LBF's tuning seed 0 QMIX ends at
# 0.96 with it (docs/results/diagnosis/README.md, "The scale without the longer exploration"); the held-out seeds:
# docs/results/defaults/.
MPESimpleSpread-v4:
  n_timesteps: !!float 2e5
  policy: GAXNetPolicy

LBF-Foraging-8x8-2p-2f-coop-v3:
  n_timesteps: !!float 1e6
  policy: GAXNetPolicy
