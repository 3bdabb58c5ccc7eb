"""The hyperparameters a tuning trial draws for a learner on a task: the search spaces of
:mod:`sb3_gaxnet.search_spaces` (which know the learners by name only) with what a task of :mod:`sb3_gaxnet.tasks`
declares (its env options, whether its envs declare a shaping potential) and the learner's Zoo files."""

from __future__ import annotations

import copy
from typing import Any

from sb3_gaxnet.reproduce.learners import TRAINED
from sb3_gaxnet.search_spaces import sample_cost_hyperparams, trial_hyperparams
from sb3_gaxnet.tasks import get_task

#: Learner name -> (Zoo file, policy override) of the trained learners (the benchmark's table).
LEARNERS = TRAINED


def learner_hyperparams(learner: str, trial, env_id: str = "UAVURLLC-v0", space: str = "full") -> dict[str, Any]:
    """The Zoo-style hyperparameters a trial draws for ``learner`` on ``env_id``'s task from ``space``
    (:data:`~sb3_gaxnet.search_spaces.SPACES`), with its policy: the override of :data:`LEARNERS`, else its Zoo
    file's (``MlpPolicy``, ``StateCriticPolicy``). ``full``: the task's env options and whether it declares a shaping
    potential shape the space (:mod:`sb3_gaxnet.tasks`); ``cost``: the learner's recommended entry
    (``zoo_configs/<algo>_tuned.yml``) is the base whose cost is searched."""
    from sb3_gaxnet.zoo import load_hyperparams

    zoo_file, policy = LEARNERS[learner]
    task = get_task(env_id)
    if space == "cost":
        base = load_hyperparams(f"{zoo_file}_tuned", env_id, fallback=task.zoo_fallback)
        return sample_cost_hyperparams(trial, {**base, "policy": policy or base["policy"]})
    policy = policy or load_hyperparams(zoo_file, env_id, fallback=task.zoo_fallback)["policy"]
    return trial_hyperparams(learner, trial, policy, dict(task.env_options), task.declares_shaping)


def task_neutral_hyperparams(learner: str, trial, env_ids: list[str]) -> dict[str, dict[str, Any]]:
    """One configuration of the full space drawn for several tasks at once (a multi-task study), as each task's
    hyperparameters: the learning rule is drawn once, over the env options of all the tasks and with potential
    shaping if any of them declares a potential; each task then gets its policy (the learner's, else its Zoo file's),
    its own env options only, and the shaping only where its envs declare a potential.

    :raises ValueError: two tasks search one env option over different choices
    """
    from sb3_gaxnet.zoo import load_hyperparams

    tasks = [get_task(env_id) for env_id in env_ids]
    options: dict[str, tuple] = {}
    for task in tasks:
        for name, choices in task.env_options.items():
            if options.setdefault(name, tuple(choices)) != tuple(choices):
                raise ValueError(
                    f"env option {name!r} has the choices {options[name]} on one task, {choices} on {task.env_id}"
                )
    zoo_file, policy = LEARNERS[learner]
    drawn = trial_hyperparams(learner, trial, policy, options, any(task.declares_shaping for task in tasks))
    per_task = {}
    for task in tasks:
        params = copy.deepcopy(drawn)
        params["policy"] = policy or load_hyperparams(zoo_file, task.env_id, fallback=task.zoo_fallback)["policy"]
        params["env_kwargs"] = {name: value for name, value in drawn["env_kwargs"].items() if name in task.env_options}
        transforms = params.pop("reward_transforms", {})
        if not task.declares_shaping:
            transforms.pop("potential_shaping", None)
        if transforms:
            params["reward_transforms"] = transforms
        per_task[task.env_id] = params
    return per_task
