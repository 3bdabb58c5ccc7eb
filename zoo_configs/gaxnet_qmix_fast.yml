# GAXNetQMIX, TUNED and batched (RL Zoo format, keyed by env id). Use it with
#   python -m sb3_gaxnet.train --algo gaxnet_qmix --env UAVURLLC-v0 --conf-file zoo_configs/gaxnet_qmix_fast.yml
# or the benchmark's --hparams fast. Same budget as the paper (5 000 episodes = 100 000 env steps),
# collected 8 episodes at a time (8 environments per iteration, 625 iterations) with 4 gradient steps
# per iteration: half the paper's 5 000 updates, so about twice as fast.
#
# Tuned by hand on seed 0 (the search is in the notes of the project's issue 4), not by Optuna:
# against the paper's settings (zoo_configs/gaxnet_qmix.yml), the learning rule has TD(lambda = 0.8)
# returns, gamma 0.9, a target copy every 50 episodes and lr 2e-3. Why: the reward that matters (+1
# per UAV in range) comes 14 slots after the start, and the advantage of one good move is about
# gamma^13 of the value scale; gamma 0.9 and lambda-returns make it visible to the learner sooner.
UAVURLLC-v0: &fast
  n_timesteps: !!float 1e5
  policy: 'GAXNetPolicy'
  n_envs: 8
  learning_rate: !!float 2e-3
  buffer_size: 5000
  batch_size: 64
  learning_starts: 0
  gamma: 0.9
  train_freq: [1, "episode"]
  gradient_steps: 4
  target_update_interval: 50
  tau: 1.0
  exploration_initial_eps: 0.3
  exploration_final_eps: 0.05
  exploration_fraction: 0.2
  max_grad_norm: 10
  mixer: 'qmix'
  td_lambda: 0.8
  policy_kwargs: "dict(hidden_dim=64, attention_dim=32, sr_mode='vector')"

UAVURLLCRandomInit-v0: *fast
UAVURLLC6-v0: *fast
UAVURLLC8-v0: *fast
