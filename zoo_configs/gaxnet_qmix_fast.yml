# GAXNetQMIX, FAST: the recommended learning rule (zoo_configs/gaxnet_qmix_tuned.yml) on a quarter of its batch.
# Use it with
#   python -m sb3_gaxnet.train --algo gaxnet_qmix --env UAVURLLC-v0 --conf-file gaxnet_qmix_fast
# or the benchmark's --hparams fast. Found by the cost study on the tuning seeds 0, 1 and 2
# (python -m sb3_gaxnet.tune --learner gaxnet --space cost --objective time-to-target; docs/results/tuning/cost/,
# v2 trial 0): 16 updates of 16 episodes per iteration of 8 episodes, where the recommended rule samples 64, ended
# at 26.0, 26.1 and 27.4 with every tuning seed reaching 26; its update costs about half as much. Before 0.2.0
# this file held a rule tuned by hand on seed 0 (gamma 0.9, TD(lambda = 0.8), 4 updates of 64); it is in the git history.
UAVURLLC-v0: &fast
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
  policy_kwargs: dict(hidden_dim=64, attention_dim=32, sr_mode='vector', share_parameters=False, dueling=True)

UAVURLLCRandomInit-v0: *fast
UAVURLLC6-v0: *fast
UAVURLLC8-v0: *fast
