"""A tuning study's report: its best trials as a table and a CSV, Optuna's plots, and the chosen configuration as
``best.json`` and as an RL Zoo file (``python -m sb3_gaxnet.tune --report``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from sb3_gaxnet.search_spaces import ADDED_PARAMETERS, PPO_LEARNERS
from sb3_gaxnet.studies import DEFAULTS, finished_trials, open_study, study_name
from sb3_gaxnet.task_spaces import LEARNERS, learner_hyperparams, task_neutral_hyperparams
from sb3_gaxnet.tasks import get_task


def write_report(args: argparse.Namespace) -> Path:
    """The study's artefacts under ``<out>/<learner>/`` (``<out>/<study>/`` off the default study): ``top10.md``,
    ``trials.csv``, ``history.png`` and ``importance.png`` (one objective) or ``pareto_front.png`` (time to target),
    ``best.json`` (the chosen trial's parameters, results and constructor arguments) and ``zoo.yml``. With time to
    target the chosen trial is the fastest of the Pareto front whose final return is at least ``--min-final``
    (else the front's best final return). A multi-task study's ``zoo.yml`` has an entry for each task."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    import optuna

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    from optuna.visualization import matplotlib as optuna_plots

    study, timed = open_study(args), args.objective == "time-to-target"
    folder = Path(args.out) / (args.learner if study_name(args) == args.learner else study_name(args))
    folder.mkdir(parents=True, exist_ok=True)
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    if timed:  # the Pareto front, fastest first
        ranked = sorted(study.best_trials, key=lambda t: t.values[1])
        eligible = [t for t in ranked if t.values[0] >= args.min_final]
        chosen = eligible[0] if eligible else max(ranked, key=lambda t: t.values[0], default=None)
        score = "Pareto front of the IQM final return and the median training seconds to the target"
        plots = (
            (lambda s: optuna_plots.plot_pareto_front(s, target_names=["final return", "seconds to target"]), "pareto_front"),
        )
    else:
        ranked = sorted(complete, key=lambda t: t.value, reverse=True)
        chosen = ranked[0] if ranked else None
        score = "IQM over seeds of the final greedy return"
        plots = ((optuna_plots.plot_optimization_history, "history"), (optuna_plots.plot_param_importances, "importance"))
    study.trials_dataframe().to_csv(folder / "trials.csv", index=False)
    names = sorted({name for trial in complete for name in trial.params})
    multi_task = len(args.env) > 1
    if multi_task:
        score = "mean over the tasks of the IQM final return scaled between random play (0) and the task's reference (1)"
    pruned = finished_trials(study) - len(complete)
    lines = [
        f"Top trials of study `{study.study_name}` ({len(complete)} complete, {pruned} pruned; score: {score})",
        "",
        f"| trial | score | {'task scores' if multi_task else 'seed returns'} | seed seconds to target | "
        + " | ".join(names)
        + " |",
        "|" + " --- |" * (4 + len(names)),
    ]
    return_format = get_task(args.env[0]).return_format
    for trial in ranked[:10]:
        if multi_task:
            seeds = ", ".join(f"{env_id} {value:.2f}" for env_id, value in trial.user_attrs.get("task_scores", {}).items())
        else:
            seeds = ", ".join(return_format.format(value) for value in trial.user_attrs.get("seed_returns", []))
        times = ", ".join("-" if t is None else f"{t:.0f}" for t in trial.user_attrs.get("seed_seconds_to_target", []))
        cells = [str(trial.params.get(name, "")) for name in names]
        values = ", ".join(f"{value:.2f}" for value in trial.values)
        lines.append(f"| {trial.number} | {values} | {seeds} | {times} | " + " | ".join(cells) + " |")
    (folder / "top10.md").write_text("\n".join(lines) + "\n")
    for plot, name in plots:
        try:
            axes = plot(study)
        except (ValueError, RuntimeError) as error:  # too few complete trials
            print(f"no {name} plot: {error}")
            continue
        axes.figure.set_size_inches(8, 5)
        axes.figure.tight_layout()
        axes.figure.savefig(folder / f"{name}.png", dpi=100)
        matplotlib.pyplot.close(axes.figure)
    if chosen is not None:
        fixed = optuna.trial.FixedTrial({**ADDED_PARAMETERS, **chosen.params})
        if multi_task:  # the arguments it stands for, on each task
            per_task = task_neutral_hyperparams(args.learner, fixed, args.env)
        else:
            per_task = {args.env[0]: learner_hyperparams(args.learner, fixed, args.env[0], args.space)}
        data = {"number": chosen.number, "score": chosen.values, "params": chosen.params, **chosen.user_attrs}
        constructor = per_task if multi_task else per_task[args.env[0]]
        (folder / "best.json").write_text(json.dumps({**data, "constructor": constructor}, indent=2, default=str) + "\n")
        (folder / "zoo.yml").write_text(zoo_file(args, chosen.number, per_task, chosen.user_attrs.get("budget")))
    return folder


def zoo_file(args: argparse.Namespace, number: int, per_task: dict[str, dict[str, Any]], budget: dict[str, Any] | None) -> str:
    """A configuration as an RL Zoo hyperparameter file with an entry per task (``per_task``: env id -> its
    hyperparameters), each for its task's default budget; ``budget`` is what the trial spent as it recorded it (None
    for trials made before the tuner recorded it: the header says so rather than guess from the command line)."""
    import yaml

    entries = {env_id: zoo_entry(args.learner, env_id, params) for env_id, params in per_task.items()}
    study = f"the Optuna study '{study_name(args)}'"
    if budget is None:
        tuned = f"TUNED by {study} (trial {number}, which did not record its seeds and budget)"
    else:
        seeds = ", ".join(map(str, budget["seeds"]))
        spent = budget.get("tasks") or {budget["env_id"]: budget}
        each = ", ".join(
            f"{task[unit]} {unit}" + (f" of {env_id}" if len(spent) > 1 else "")
            for env_id, task in spent.items()
            for unit in ("steps", "episodes")
            if unit in task
        )
        tuned = f"TUNED on seeds {seeds} by {study} (trial {number}; {each} per seed and trial)"
    options = "".join(
        f" --{name} {getattr(args, name)}" for name in ("space", "objective") if getattr(args, name) != DEFAULTS[name]
    )
    header = (
        f"# {LEARNERS[args.learner][0]}: {tuned}, reported\n"
        f"# on held-out seeds. Written by python -m sb3_gaxnet.tune --learner {args.learner} --env {' '.join(args.env)}"
        f"{options} --report.\n"
    )
    return header + yaml.safe_dump(entries, sort_keys=False)


def zoo_entry(learner: str, env_id: str, params: dict[str, Any]) -> dict[str, Any]:
    """``learner``'s hyperparameters ``params`` as the Zoo entry of ``env_id``, for its task's default budget."""
    from sb3_gaxnet.zoo import load_hyperparams

    task = get_task(env_id)
    zoo_algo = LEARNERS[learner][0]
    params = dict(params)
    if isinstance(params.get("train_freq"), tuple):  # a cost study's base entry, as load_hyperparams reads it
        params["train_freq"] = list(params["train_freq"])
    config = task.make_config(params.get("env_kwargs") or {})
    n_timesteps = task.joint_steps(task.budget.train, config)
    if learner in PPO_LEARNERS:  # SB3 counts agent-steps on the per-agent VecEnv: N per step
        n_timesteps *= len(task.make_env(1, config, 0, None).action_space.nvec)
        fixed: dict[str, Any] = {}
        policy_kwargs = params.pop("policy_kwargs")
    else:  # the network sizes the studies keep fixed: those of the paper's Zoo file
        fixed = {"buffer_size": 5000, "learning_starts": 0, "train_freq": [1, "episode"], "max_grad_norm": 10, "mixer": "qmix"}
        paper = load_hyperparams(zoo_algo, env_id, fallback=task.zoo_fallback)["policy_kwargs"]
        policy_kwargs = {**paper, **params.pop("policy_kwargs")}
    return {
        "n_timesteps": float(n_timesteps),
        "policy": params.pop("policy"),
        "n_envs": params.pop("n_envs"),
        **fixed,
        **params,
        "policy_kwargs": "dict(" + ", ".join(f"{key}={value!r}" for key, value in policy_kwargs.items()) + ")",
    }
