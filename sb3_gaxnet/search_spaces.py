"""The search spaces of ``python -m sb3_gaxnet.tune`` and of the RL Zoo's ``--optimize``: one per family of
learners, :func:`sample_hyperparams` for the value learners (GAXNetQMIX's ``gaxnet``, ``attention``, ``qmix``)
and :func:`sample_ppo_hyperparams` for the PPO ones (``ps_ppo``, ``mappo``), with the known configurations a
new study starts from.

The Optuna parameters keep their names as the space grows (old studies still read); what they stand for are
constructor arguments (``reward_transforms``, ``replay_buffer_class`` and ``replay_buffer_kwargs`` as the Zoo
files write them). This module knows the learners by name only, so that the Zoo, the tuner and the benchmark
can all import it.
"""

from __future__ import annotations

from typing import Any

#: The learners trained by PPO, whose search space is :func:`sample_ppo_hyperparams`; the others are value
#: learners (:func:`sample_hyperparams`).
PPO_LEARNERS = ("ps_ppo", "mappo")
#: ``replay_buffer_kwargs`` of the prioritised episode replay when a trial draws it.
PRIORITIZED_REPLAY = {"alpha": 0.6, "beta": 0.4}

#: Target-network updates: a hard copy every k episodes, or Polyak averaging after every rollout.
TARGET_UPDATES = {
    "hard_25": {"tau": 1.0, "target_update_interval": 25},
    "hard_50": {"tau": 1.0, "target_update_interval": 50},
    "hard_100": {"tau": 1.0, "target_update_interval": 100},
    "hard_200": {"tau": 1.0, "target_update_interval": 200},
    "polyak_0.01": {"tau": 0.01, "target_update_interval": 1},
    "polyak_0.05": {"tau": 0.05, "target_update_interval": 1},
}


#: The env options of the UAV task a study searches (a task's ``env_options`` in :mod:`sb3_gaxnet.tasks`).
UAV_ENV_OPTIONS = {"time_feature": (False, True), "shaping_separation": (0.0, 5.0)}


def sample_hyperparams(
    trial, n_envs: int | None = None, env_options: dict[str, tuple] | None = None, shaping: bool = True
) -> dict[str, Any]:
    """The search space: one configuration drawn by an Optuna ``trial``. The RL Zoo's ``--optimize`` uses
    it too (:func:`sb3_gaxnet.zoo.sample_gaxnet_qmix_params`), with the Zoo's ``n_envs`` and without the
    env options (the Zoo builds the env from ``--env-kwargs``). On another task than the UAV task the env
    options are that task's (``env_options``), and ``shaping_coef`` is fixed at 0 where its envs declare no
    shaping potential (``shaping=False``).

    ============================  =====================================================================
    trial parameter               range (what it sets)
    ============================  =====================================================================
    ``n_envs``                    4, 8, 16: episodes collected per iteration
    ``updates_per_episode``       0.5, 1, 2, 4: ``gradient_steps = updates_per_episode * n_envs``
    ``gamma``                     0.9, 0.95, 0.98, 0.99, 0.995, 1.0
    ``td_lambda``                 0, 0.5, 0.8, 0.9
    ``target``                    a hard copy every 25, 50, 100 or 200 episodes, or Polyak tau 0.01, 0.05
    ``learning_rate``             3e-4 to 3e-3, log-uniform
    ``lr_decay``                  constant, or linear to 0 over the run (the Zoo's ``lin_``)
    ``batch_size``                32, 64, 128 episodes
    ``exploration_initial_eps``   0.3, 0.6, 1.0
    ``exploration_final_eps``     0.01, 0.05
    ``exploration_fraction``      0.05, 0.1, 0.2, 0.4
    ``share_parameters``          one set of agent weights (with an agent id), or one per agent
    ``mixer``                     ``qmix`` or ``vdn`` (the sum)
    ``dueling``                   a dueling head on every agent's Q (V + A - mean A)
    ``shaping_coef``              0, 1, 3: ``reward_transforms={"potential_shaping": c}`` (c > 0), potential-based
                                  shaping of the training reward
    ``agent_td_coef``             0 or 1: the per-agent TD loss on each agent's part of the reward
    ``prioritized_replay``        uniform or prioritised episode replay (``PrioritizedEpisodeReplayBuffer``,
                                  :data:`PRIORITIZED_REPLAY`)
    ``time_feature``              the task's time feature, with episode ends as terminations
    ``shaping_separation``        0 or 5: weight of the separation term of the task's shaping potential
    ============================  =====================================================================

    :param n_envs: a fixed number of environments (recorded as a one-choice parameter), or None to search it
    :param env_options: the env options searched and their choices (default: the UAV task's,
        :data:`UAV_ENV_OPTIONS`, the last two rows above)
    :param shaping: search potential shaping (its env declares a potential)
    :return: the constructor arguments of ``GAXNetQMIX`` plus ``n_envs`` and, unless ``n_envs`` is
        given, ``env_kwargs``
    """
    with_env_options = n_envs is None
    n_envs = trial.suggest_categorical("n_envs", [4, 8, 16] if n_envs is None else [n_envs])
    updates = trial.suggest_categorical("updates_per_episode", [0.5, 1.0, 2.0, 4.0])
    learning_rate = trial.suggest_float("learning_rate", 3e-4, 3e-3, log=True)
    params: dict[str, Any] = {
        "n_envs": n_envs,
        "gradient_steps": max(1, round(updates * n_envs)),
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99, 0.995, 1.0]),
        "td_lambda": trial.suggest_categorical("td_lambda", [0.0, 0.5, 0.8, 0.9]),
        **TARGET_UPDATES[trial.suggest_categorical("target", list(TARGET_UPDATES))],
        "learning_rate": f"lin_{learning_rate!r}" if trial.suggest_categorical("lr_decay", [False, True]) else learning_rate,
        "batch_size": trial.suggest_categorical("batch_size", [32, 64, 128]),
        "exploration_initial_eps": trial.suggest_categorical("exploration_initial_eps", [0.3, 0.6, 1.0]),
        "exploration_final_eps": trial.suggest_categorical("exploration_final_eps", [0.01, 0.05]),
        "exploration_fraction": trial.suggest_categorical("exploration_fraction", [0.05, 0.1, 0.2, 0.4]),
        "mixer": trial.suggest_categorical("mixer", ["qmix", "vdn"]),
        "policy_kwargs": {
            "share_parameters": trial.suggest_categorical("share_parameters", [False, True]),
            "dueling": trial.suggest_categorical("dueling", [False, True]),
        },
    }
    if coef := trial.suggest_categorical("shaping_coef", [0.0, 1.0, 3.0] if shaping else [0.0]):
        params["reward_transforms"] = {"potential_shaping": coef}
    params["agent_td_coef"] = trial.suggest_categorical("agent_td_coef", [0.0, 1.0])
    if trial.suggest_categorical("prioritized_replay", [False, True]):
        params["replay_buffer_class"] = "PrioritizedEpisodeReplayBuffer"
        params["replay_buffer_kwargs"] = dict(PRIORITIZED_REPLAY)
    options = UAV_ENV_OPTIONS if env_options is None else env_options
    if with_env_options:
        params["env_kwargs"] = {name: trial.suggest_categorical(name, list(choices)) for name, choices in options.items()}
    return params


#: Trial parameters of the rule hand-tuned on seed 0 (``zoo_configs/*_fast.yml`` before 0.2.0), enqueued as a study's
#: first trial.
HAND_TUNED = {
    "n_envs": 8,
    "updates_per_episode": 0.5,
    "gamma": 0.9,
    "td_lambda": 0.8,
    "target": "hard_50",
    "learning_rate": 2e-3,
    "lr_decay": False,
    "batch_size": 64,
    "exploration_initial_eps": 0.3,
    "exploration_final_eps": 0.05,
    "exploration_fraction": 0.2,
    "share_parameters": False,
    "mixer": "qmix",
    "dueling": False,
    "shaping_coef": 0.0,
    "agent_td_coef": 0.0,
    "prioritized_replay": False,
    "time_feature": False,
    "shaping_separation": 0.0,
}
#: Values of the parameters the search space gained later, as studies made before them ran (their reports
#: rebuild a trial's configuration with them).
ADDED_PARAMETERS = {"mixer": "qmix", "dueling": False, "agent_td_coef": 0.0, "shaping_separation": 0.0}
#: The same with the finite-horizon reading of the task (time feature, undiscounted, one update per episode).
TIME_AWARE = {**HAND_TUNED, "updates_per_episode": 1.0, "gamma": 1.0, "time_feature": True}


def sample_ppo_hyperparams(trial) -> dict[str, Any]:
    """The search space of the PPO learners (PS-PPO and the MAPPO-style variant, on the per-agent
    VecEnv of :func:`sb3_gaxnet.ps_ppo.make_ps_ppo_env`, 4 entries per copy of the task):

    ============================  =====================================================================
    trial parameter               range (what it sets)
    ============================  =====================================================================
    ``n_envs``                    4, 8, 16 copies of the task
    ``n_steps``                   40, 80, 160 steps per entry and rollout (2, 4, 8 episodes)
    ``batch_size``                64, 128, 256, 512 agent-steps per minibatch
    ``n_epochs``                  4, 10, 15
    ``learning_rate``             1e-4 to 3e-3, log-uniform
    ``lr_decay``                  constant, or linear to 0 over the run (the Zoo's ``lin_``)
    ``gamma``                     0.9, 0.95, 0.98, 0.99, 0.995, 1.0
    ``gae_lambda``                0.9, 0.95, 0.98, 1.0
    ``clip_range``                0.1, 0.2, 0.3
    ``ent_coef``                  0, 0.001, 0.01, 0.03
    ``vf_coef``                   0.25, 0.5, 1.0
    ``max_grad_norm``             0.5, 1, 10
    ``net_width``                 64, 128, 256 units in the two hidden layers of actor and critic
    ``normalize``                 observations normalised with running statistics (``VecNormalize``)
    ``time_feature``              the task's time feature, with episode ends as terminations
    ============================  =====================================================================

    :return: the PPO constructor arguments plus ``n_envs``, ``normalize`` and ``env_kwargs``
    """
    learning_rate = trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True)
    width = trial.suggest_categorical("net_width", [64, 128, 256])
    return {
        "n_envs": trial.suggest_categorical("n_envs", [4, 8, 16]),
        "n_steps": trial.suggest_categorical("n_steps", [40, 80, 160]),
        "batch_size": trial.suggest_categorical("batch_size", [64, 128, 256, 512]),
        "n_epochs": trial.suggest_categorical("n_epochs", [4, 10, 15]),
        "learning_rate": f"lin_{learning_rate!r}" if trial.suggest_categorical("lr_decay", [False, True]) else learning_rate,
        "gamma": trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99, 0.995, 1.0]),
        "gae_lambda": trial.suggest_categorical("gae_lambda", [0.9, 0.95, 0.98, 1.0]),
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "ent_coef": trial.suggest_categorical("ent_coef", [0.0, 0.001, 0.01, 0.03]),
        "vf_coef": trial.suggest_categorical("vf_coef", [0.25, 0.5, 1.0]),
        "max_grad_norm": trial.suggest_categorical("max_grad_norm", [0.5, 1.0, 10.0]),
        "policy_kwargs": {"net_arch": {"pi": [width, width], "vf": [width, width]}},
        "normalize": trial.suggest_categorical("normalize", [False, True]),
        "env_kwargs": {"time_feature": trial.suggest_categorical("time_feature", [False, True])},
    }


#: Trial parameters of the untuned PPO settings (``zoo_configs/ppo.yml``), enqueued as a PPO study's first trial.
PPO_DEFAULTS = {
    "n_envs": 8,
    "n_steps": 80,
    "batch_size": 256,
    "n_epochs": 10,
    "learning_rate": 3e-4,
    "lr_decay": False,
    "gamma": 0.99,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.01,
    "vf_coef": 0.5,
    "max_grad_norm": 0.5,
    "net_width": 64,
    "normalize": False,
    "time_feature": False,
}


#: ``--space``: ``full`` searches the whole learning rule (:func:`sample_hyperparams`, :func:`sample_ppo_hyperparams`);
#: ``cost`` keeps a recommended rule and searches what an iteration costs (:func:`sample_cost_hyperparams`).
SPACES = ("full", "cost")


def sample_cost_hyperparams(trial, base: dict[str, Any]) -> dict[str, Any]:
    """The cost space of a value learner: its recommended configuration ``base`` (Zoo-style hyperparameters, such as
    ``zoo_configs/gaxnet_qmix_tuned.yml``'s entry) with its learning rule kept (targets, replay, shaping, exploration,
    env options) and what sets the work per unit of learning searched, for a study of the time to a target
    (``--objective time-to-target``):

    ============================  =====================================================================
    trial parameter               range (what it sets)
    ============================  =====================================================================
    ``n_envs``                    8, 16, 32: episodes collected per iteration
    ``updates_per_episode``       0.125, 0.25, 0.5, 1, 2: ``gradient_steps = updates_per_episode * n_envs`` (the
                                  recommended rule makes 2 of 64 episodes)
    ``batch_size``                16, 32, 64 episodes
    ``hidden_dim``                32, 64: the encoder and recurrent width
    ``attention_dim``             16, 32: the query/key/value width (attention policies only)
    ``learning_rate``             1e-3 to 6e-3, log-uniform, with ``base``'s schedule (constant or ``lin_``)
    ``target_update_interval``    a hard copy every 50, 100 or 200 episodes
    ============================  =====================================================================

    :return: ``base`` with these replaced (and without its ``n_timesteps``: the budget is the study's)
    """
    n_envs = trial.suggest_categorical("n_envs", [8, 16, 32])
    updates = trial.suggest_categorical("updates_per_episode", [0.125, 0.25, 0.5, 1.0, 2.0])
    policy_kwargs = {**base.get("policy_kwargs", {}), "hidden_dim": trial.suggest_categorical("hidden_dim", [32, 64])}
    if "attention_dim" in policy_kwargs or base.get("policy") in ("GAXNetPolicy", "AttentionPolicy"):
        policy_kwargs["attention_dim"] = trial.suggest_categorical("attention_dim", [16, 32])
    learning_rate = trial.suggest_float("learning_rate", 1e-3, 6e-3, log=True)
    decays = isinstance(base.get("learning_rate"), str) and base["learning_rate"].startswith("lin_")
    params = {key: value for key, value in base.items() if key != "n_timesteps"}
    return {
        **params,
        "n_envs": n_envs,
        "gradient_steps": max(1, round(updates * n_envs)),
        "batch_size": trial.suggest_categorical("batch_size", [16, 32, 64]),
        "learning_rate": f"lin_{learning_rate!r}" if decays else learning_rate,
        "tau": 1.0,
        "target_update_interval": trial.suggest_categorical("target_update_interval", [50, 100, 200]),
        "policy_kwargs": policy_kwargs,
    }


#: Trial parameters a new cost study starts from: the recommended rule's updates on a quarter of its batch, and half
#: its updates per episode on half its batch.
COST_STARTS = [
    {
        "n_envs": 8,
        "updates_per_episode": 2.0,
        "batch_size": 16,
        "hidden_dim": 64,
        "attention_dim": 32,
        "learning_rate": 0.0020857392134670644,
        "target_update_interval": 100,
    },
    {
        "n_envs": 8,
        "updates_per_episode": 1.0,
        "batch_size": 32,
        "hidden_dim": 64,
        "attention_dim": 32,
        "learning_rate": 0.0020857392134670644,
        "target_update_interval": 100,
    },
]


def trial_hyperparams(
    learner: str, trial, policy: str, env_options: dict[str, tuple] | None = None, shaping: bool = True
) -> dict[str, Any]:
    """The Zoo-style hyperparameters a trial draws from ``learner``'s search space, with ``policy`` (value learners:
    ``env_options`` and ``shaping`` as :func:`sample_hyperparams` takes them)."""
    if learner in PPO_LEARNERS:
        return {"policy": policy, **sample_ppo_hyperparams(trial)}
    return {"policy": policy, **sample_hyperparams(trial, env_options=env_options, shaping=shaping)}


def enqueued_trials(learner: str, space: str = "full") -> list[dict[str, Any]]:
    """The configurations a new study of ``learner`` over ``space`` starts with (known settings, so TPE starts there)."""
    if space == "cost":
        return [dict(start) for start in COST_STARTS]
    return [PPO_DEFAULTS] if learner in PPO_LEARNERS else [HAND_TUNED, TIME_AWARE]
