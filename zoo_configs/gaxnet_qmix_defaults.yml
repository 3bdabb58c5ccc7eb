# gaxnet_qmix: the CONSTRUCTOR'S DEFAULTS (docs/algorithm.rst, "Defaults"). Each entry names only the budget and the
# policy, so `--conf-file gaxnet_qmix_defaults` trains what `GAXNetQMIX(env)` trains: one env, TD(lambda = 0.5), two
# updates of 64 episodes per episode, prioritised replay, the per-agent TD loss, dueling heads, one set of agent
# weights shared by all (with an agent id), shaping and a collision cost where the env declares them, the reward
# scale at 0.2, the env's remaining-time input. `make train` runs its UAVURLLC-v0 entry. Measured on the held-out
# seeds 20 to 24 (docs/results/defaults/): 25.6 [24.7, 26.6], 0.09 collisions per episode.
UAVURLLC-v0:
  n_timesteps: 100000.0
  policy: GAXNetPolicy

MPESimpleSpread-v4:
  n_timesteps: 200000.0
  policy: GAXNetPolicy

LBF-Foraging-8x8-2p-2f-coop-v3:
  n_timesteps: 1000000.0
  policy: GAXNetPolicy
