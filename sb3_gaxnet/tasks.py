"""The task registry: what the benchmark needs to know of a task, registered once per Gymnasium env id.

A :class:`Task` says how to build the task's joint ``VecEnv`` (the value learners'), its per-agent PPO
``VecEnv`` where it has one (:class:`PPOFace`), its reference policies, how a policy is evaluated on it and
what the tables show of that evaluation, in which unit its training budget counts and the default budgets,
and which Zoo entries it reads (the Zoo files are keyed by env id). :mod:`sb3_gaxnet.reproduce` runs every
task through one runner by reading this registry.

Registered here:

* the UAV task, ``UAVURLLC-v0`` and its presets (:data:`uav_urllc.JOINT_ENV_IDS`): the batched
  :class:`~uav_urllc.UAVURLLCVecEnv`, PS-PPO's env (:func:`sb3_gaxnet.ps_ppo.make_ps_ppo_env`), the greedy
  chase and random play, :func:`sb3_gaxnet.evaluation.evaluate` with its URLLC measures, budgets in
  episodes of 20 slots, a time-to-target threshold of 26;
* MPE's cooperative navigation, ``MPESimpleSpread-v4`` (the ``mpe`` extra), with random play and the
  scripted :class:`~sb3_gaxnet.mpe.FixedAssignmentPolicy`, and LBF's ``LBF-Foraging-8x8-2p-2f-coop-v3`` (the ``lbf``
  extra), with random play: tasks of :func:`joint_env_task` (returns only, budgets in joint env steps, PPO on
  the agents' ``own`` observations, no threshold). An extra is imported when its env is first made, so an uninstalled one fails
  only where its task is used, with an error naming the extra.

A task of your own is a Gymnasium id of a joint env (a PettingZoo parallel env in
:class:`~sb3_gaxnet.PettingZooJointEnv`, say) and one line; ``docs/reproducing.rst`` has the recipe:

.. code-block:: python

    register_task(joint_env_task("MyTask-v0", target=10.0, zoo_fallback="MPESimpleSpread-v4"))
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecMonitor, VecNormalize

import uav_urllc
from sb3_gaxnet.common.agent_vec_env import AgentVecEnv, own_observations
from sb3_gaxnet.evaluation import EvaluationResult, RandomPolicy, evaluate
from sb3_gaxnet.lbf import FORAGING_ID
from sb3_gaxnet.mpe import SIMPLE_SPREAD_ID, FixedAssignmentPolicy
from uav_urllc import ClairvoyantPolicy, GreedyChasePolicy, UAVURLLCConfig, UAVURLLCVecEnv, upper_bounds

#: Anything with SB3's ``predict(observation, state, episode_start, deterministic)`` on the joint observation.
Policy = Any
#: ``--smoke`` hyperparameters: (name, value) pairs replacing the Zoo entry's.
Overrides = tuple[tuple[str, Any], ...]


@dataclasses.dataclass(frozen=True)
class RunBudget:
    """A run's budget: its training, in its task's unit, and the sizes of its greedy evaluations.

    :param train: training episodes or joint env steps (:attr:`Task.unit`)
    :param eval_every: training episodes or joint env steps between the evaluations during training
    :param eval_episodes: episodes of each evaluation during training
    :param final_episodes: episodes of the final evaluation
    """

    train: int
    eval_every: int
    eval_episodes: int
    final_episodes: int


class Reference(NamedTuple):
    """A reference policy of a task: its label in the tables, and ``make(config, seed, episodes)`` returning it for
    the evaluation of the episodes seeded ``episodes`` (a ``range``; a clairvoyant reference plans them)."""

    label: str
    make: Callable[[Any, int, range], Policy]


class Metric(NamedTuple):
    """A measure of a task's evaluation (a key of its result's ``summary()``) in the results tables: the
    column ``key`` of ``results.csv``, and of ``results.md`` under ``header`` unless that is None."""

    summary_key: str
    key: str
    header: str | None = None
    fmt: str = "{:.2f}"


class PPOFace(NamedTuple):
    """How SB3's PPO trains on a task (PS-PPO, MAPPO): ``make_env(n_envs, config, seed, monitor_file, *,
    with_state, normalize)`` returns a ``VecEnv`` of ``n_envs`` copies of the task with one entry per agent,
    ``actor(model)`` plays the trained model on the joint env, and ``smoke_overrides`` are ``--smoke``'s."""

    make_env: Callable[..., VecEnv]
    actor: Callable[[Any], Policy]
    smoke_overrides: Overrides = ()


@dataclasses.dataclass(frozen=True)
class Task:
    """A task of the benchmark. ``config`` below is what :attr:`make_config` returns: the object every
    factory and the evaluation take (the UAV task's :class:`~uav_urllc.UAVURLLCConfig`, a joint env's
    ``gym.make`` keywords).

    :param env_id: its Gymnasium id, also its key in the Zoo files
    :param make_config: ``make_config(env_kwargs)``: the task with a run's env options (the ``env_kwargs``
        of its hyperparameters) on top of the id's own
    :param make_env: ``make_env(n_envs, config, seed, monitor_file)``: the value learners' joint ``VecEnv`` of
        ``n_envs`` copies, copy i's first episode seeded ``seed + i``, monitored (``VecMonitor``) into
        ``monitor_file`` (None: nowhere)
    :param evaluate: ``evaluate(policy, episodes, seed, config)``: the greedy evaluation of ``episodes``
        episodes, episode i seeded ``seed + i``, as a :attr:`result_type` (with ``returns`` and ``summary()``)
    :param result_type: the dataclass of an evaluation; a run saves its fields but ``config`` as
        ``final.npz`` and the tables read them back as ``result_type(config=config, **arrays)``
    :param references: name -> the task's reference policies (learners that are not trained)
    :param unit: what its budgets count: ``"episodes"`` or ``"steps"`` (joint env steps)
    :param budget: the default budget of a run
    :param smoke: the budget of ``--smoke``
    :param smoke_overrides: hyperparameters of the value learners under ``--smoke`` (batches small enough to
        train within :attr:`smoke`)
    :param episode_length: ``episode_length(config)``, the steps of an episode, for a task counted in episodes
    :param ppo: how PPO trains on it; None: the PPO learners cannot run on it
    :param target: the default return threshold of the time-to-target columns (None: no threshold)
    :param zoo_fallback: the Zoo entry read when a Zoo file has none for :attr:`env_id` (None: none)
    :param metrics: the measures of its evaluation shown in the tables, after the returns
    :param seed_metrics: ``seeds.csv`` column -> summary key, after the return of each seed
    :param env_options: the env options a tuning study searches, with their choices (``env_kwargs`` the task's
        envs take: a ``gym.make`` keyword or a config field)
    :param ceiling: ``ceiling(config, episodes)``: an exact upper bound of the mean return of the episodes seeded
        ``episodes`` (a ``range``), shown as a row of the results tables (None: the task knows none)
    :param declares_shaping: whether its envs declare a ``shaping_potential`` (a study then searches potential
        shaping; elsewhere the reward transform would be refused)
    :param report: ``"module:function"`` drawing its own figures and tables, called as ``function(root, rows,
        curves, finals, references)`` (the arguments of :func:`sb3_gaxnet.reproduce.reports.aggregate`'s
        tables) and returning Markdown to append to the results table (None: nothing more)
    :param score_reference: the return that scores 1 in a multi-task tuning study's normalised score (random play
        scores 0; :meth:`score_range`): the name of one of its :attr:`references`, or a number (None: the task
        cannot join a multi-task study)
    :param return_format: how its tables write a return (``str.format``, e.g. ``"{:.3f}"`` for returns between 0 and 1)
    :param settle_tolerance: how far from its final evaluation a learning curve may be once it has settled (the
        time-to-settle columns), in return units: about three times the noise of an evaluation's mean return
    """

    env_id: str
    make_config: Callable[[dict[str, Any]], Any]
    make_env: Callable[[int, Any, int, str | None], VecEnv]
    evaluate: Callable[[Policy, int, int, Any], Any]
    result_type: type
    references: Mapping[str, Reference]
    unit: str
    budget: RunBudget
    smoke: RunBudget
    smoke_overrides: Overrides = ()
    episode_length: Callable[[Any], int] | None = None
    ppo: PPOFace | None = None
    target: float | None = None
    zoo_fallback: str | None = None
    metrics: tuple[Metric, ...] = ()
    seed_metrics: Mapping[str, str] = dataclasses.field(default_factory=dict)
    env_options: Mapping[str, tuple[Any, ...]] = dataclasses.field(default_factory=dict)
    ceiling: Callable[[Any, range], float] | None = None
    declares_shaping: bool = False
    report: str | None = None
    score_reference: str | float | None = None
    return_format: str = "{:.1f}"
    settle_tolerance: float = 0.5

    def __post_init__(self) -> None:
        if self.unit not in ("episodes", "steps"):
            raise ValueError(f"unit must be 'episodes' or 'steps', got {self.unit!r}")
        if self.unit == "episodes" and self.episode_length is None:
            raise ValueError(f"{self.env_id} counts its budget in episodes, so it needs episode_length")

    def joint_steps(self, budget: int, config: Any) -> int:
        """The joint env steps of a training budget of ``budget`` units."""
        return budget * self.episode_length(config) if self.unit == "episodes" else budget

    def score_range(self, config: Any, episodes: range) -> tuple[float, float]:
        """The mean returns of random play and of :attr:`score_reference` on the episodes seeded ``episodes``: what
        scores 0 and 1 in a multi-task study (a return ``r`` scores ``(r - low) / (high - low)``).

        :raises ValueError: the task has no :attr:`score_reference`, or its reference is no better than random play
        """
        if self.score_reference is None:
            raise ValueError(f"{self.env_id} declares no score_reference, so it cannot join a multi-task study")

        def mean_return(name: str) -> float:
            policy = self.references[name].make(config, 0, episodes)
            return float(self.evaluate(policy, len(episodes), episodes.start, config).returns.mean())

        low = mean_return("random")
        reference = self.score_reference
        high = mean_return(reference) if isinstance(reference, str) else float(reference)
        if not high > low:
            raise ValueError(
                f"{self.env_id}: its score reference {reference!r} ({high}) is no better than random play ({low})"
            )
        return low, high


#: The registered tasks, by env id (:func:`register_task`, :func:`get_task`).
TASKS: dict[str, Task] = {}


def register_task(task: Task) -> Task:
    """Register ``task`` under its env id (replacing the task registered there, if any); returns it."""
    TASKS[task.env_id] = task
    return task


def get_task(env_id: str) -> Task:
    """The task registered for ``env_id``.

    :raises KeyError: none is (the message lists the registered ids)
    """
    try:
        return TASKS[env_id]
    except KeyError:
        raise KeyError(
            f"no task is registered for {env_id!r}; the registered ones are {sorted(TASKS)} "
            "(sb3_gaxnet.tasks.register_task adds one)"
        ) from None


# ---------------------------------------------------------------------------------------------------- the UAV task


def _uav_config(env_id: str, env_kwargs: dict[str, Any]) -> UAVURLLCConfig:
    return UAVURLLCConfig(**{**gym.spec(env_id).kwargs, **env_kwargs})


def _uav_vec_env(n_envs: int, config: UAVURLLCConfig, seed: int, monitor_file: str | None) -> VecEnv:
    """The value learners' training env: the batched task, seeded, with a monitor file."""
    venv = UAVURLLCVecEnv(n_envs, config=config)
    venv.seed(seed)
    return VecMonitor(venv, filename=monitor_file)


def _uav_ppo_env(
    n_envs: int, config: UAVURLLCConfig, seed: int, monitor_file: str | None, *, with_state: bool, normalize: bool
) -> VecEnv:
    from sb3_gaxnet.ps_ppo import make_ps_ppo_env

    return make_ps_ppo_env(
        n_envs, seed=seed, with_state=with_state, normalize=normalize, monitor_file=monitor_file, config=config
    )


def _shared_policy_actor(model) -> Policy:
    from sb3_gaxnet.ps_ppo import SharedPolicyActor

    return SharedPolicyActor(model)


def _uav_evaluate(policy: Policy, episodes: int, seed: int, config: UAVURLLCConfig) -> EvaluationResult:
    return evaluate(policy, episodes, seed=seed, config=config)


#: The UAV evaluation's measures in the tables (:meth:`~sb3_gaxnet.evaluation.EvaluationResult.summary`).
UAV_METRICS = (
    Metric("collisions_per_episode", "collisions", "collisions / episode"),
    Metric("time_in_range_frac", "in_range", "slots in range"),
    Metric("agent_arrival_slot", "arrival", "UAV arrival slot", "{:.1f}"),
    Metric("agent_arrival_slot_last", "last_arrival", "last UAV's arrival slot", "{:.1f}"),
    Metric("agent_slots_out_after_arrival", "out_after_arrival", "slots out of range after arrival / UAV"),
    Metric("approach_detour_m", "detour_m", "approach detour / UAV [m]", "{:.0f}"),
    Metric("approach_detour_m_worst", "worst_detour_m", "worst UAV's detour [m]", "{:.0f}"),
    Metric("latency_mean_capped_us", "latency_us", "mean latency [us]", "{:.0f}"),
    Metric("latency_mean_capped_us_after_arrival", "latency_after_arrival_us", "latency after arrival [us]", "{:.1f}"),
    Metric("reliability_ok_frac", "reliability", "slots at 1e-7"),
    Metric("sr_asymmetry_mse", "sr_asymmetry_mse"),
    Metric("attention_asymmetry_mse", "attention_asymmetry_mse"),
)


def uav_task(env_id: str) -> Task:
    """The UAV task on one of its joint ids (:data:`uav_urllc.JOINT_ENV_IDS`)."""
    return Task(
        env_id=env_id,
        make_config=functools.partial(_uav_config, env_id),
        make_env=_uav_vec_env,
        evaluate=_uav_evaluate,
        result_type=EvaluationResult,
        references={
            "greedy": Reference("greedy chase", lambda config, seed, episodes: GreedyChasePolicy(config)),
            "clairvoyant": Reference(
                "clairvoyant planner", lambda config, seed, episodes: ClairvoyantPolicy(config, episodes)
            ),
            "random": Reference("random", lambda config, seed, episodes: RandomPolicy(seed)),
        },
        unit="episodes",
        budget=RunBudget(train=5000, eval_every=100, eval_episodes=20, final_episodes=100),
        smoke=RunBudget(train=20, eval_every=10, eval_episodes=4, final_episodes=4),
        smoke_overrides=(("batch_size", 4), ("buffer_size", 50)),
        episode_length=lambda config: config.episode_length,
        ppo=PPOFace(_uav_ppo_env, _shared_policy_actor, smoke_overrides=(("n_steps", 20), ("batch_size", 64))),
        target=26.0,
        zoo_fallback="UAVURLLC-v0",
        metrics=UAV_METRICS,
        seed_metrics={"collisions": "collisions_per_episode"},
        env_options={"time_feature": (False, True), "shaping_separation": (0.0, 5.0)},
        ceiling=lambda config, episodes: float(upper_bounds(config, episodes).mean()),
        declares_shaping=True,
        report="sb3_gaxnet.reproduce.reports:paper_report",
        score_reference="greedy",
    )


# ------------------------------------------------------------------------------------------ joint Gymnasium envs


@dataclasses.dataclass
class EpisodeReturns:
    """The evaluation of a task that measures returns only (:func:`joint_env_task`)."""

    config: dict[str, Any]  # the env's keywords
    returns: np.ndarray  # (E,) episode returns

    def summary(self) -> dict[str, float]:
        return {"return_mean": float(self.returns.mean()), "return_std": float(self.returns.std())}


def evaluate_returns(policy: Policy, env_id: str, episodes: int, seed: int, env_kwargs: dict | None = None) -> np.ndarray:
    """Greedy returns of ``episodes`` episodes of ``env_id``, episode i seeded ``seed + i`` (SB3's
    ``evaluate_policy``, one episode per environment of a ``DummyVecEnv``)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    env = make_vec_env(env_id, n_envs=episodes, seed=seed, env_kwargs=env_kwargs)
    try:
        returns, _ = evaluate_policy(policy, env, n_eval_episodes=episodes, deterministic=True, return_episode_rewards=True)
    finally:
        env.close()
    return np.asarray(returns, dtype=np.float64)


def _joint_evaluate(env_id: str, policy: Policy, episodes: int, seed: int, config: dict[str, Any]) -> EpisodeReturns:
    return EpisodeReturns(config, evaluate_returns(policy, env_id, episodes, seed, config))


def _joint_copies(env_id: str, n_envs: int, config: dict[str, Any], seed: int) -> DummyVecEnv:
    venv = DummyVecEnv([lambda: gym.make(env_id, **config)] * n_envs)
    venv.seed(seed)  # copy i's first episode has seed + i
    return venv


def _joint_vec_env(env_id: str, n_envs: int, config: dict[str, Any], seed: int, monitor_file: str | None) -> VecEnv:
    return VecMonitor(_joint_copies(env_id, n_envs, config, seed), filename=monitor_file)


def _joint_ppo_env(
    env_id: str, n_envs: int, config: dict[str, Any], seed: int, monitor_file: str | None, *, with_state: bool, normalize: bool
) -> VecEnv:
    """PPO's per-agent env of a joint env task: :class:`~sb3_gaxnet.common.agent_vec_env.AgentVecEnv` over its copies."""
    venv = VecMonitor(AgentVecEnv(_joint_copies(env_id, n_envs, config, seed), with_state=with_state), monitor_file)
    return VecNormalize(venv, norm_obs=True, norm_reward=False) if normalize else venv


def _own_observation_actor(model) -> Policy:
    from sb3_gaxnet.ps_ppo import SharedPolicyActor

    return SharedPolicyActor(model, own_observations)


def _joint_random(env_id: str, config: dict[str, Any], seed: int, episodes: range) -> RandomPolicy:
    probe = gym.make(env_id, **config)
    try:
        return RandomPolicy(seed, n_actions=int(probe.action_space.nvec[0]))
    finally:
        probe.close()


#: The default budgets of :func:`joint_env_task` (MPE's 200 000 steps are 8 000 episodes of 25 steps).
JOINT_BUDGET = RunBudget(train=200_000, eval_every=10_000, eval_episodes=32, final_episodes=100)
JOINT_SMOKE = RunBudget(train=400, eval_every=200, eval_episodes=2, final_episodes=2)
JOINT_PPO_SMOKE = (("n_steps", 16), ("batch_size", 32))


def joint_env_task(env_id: str, references: Mapping[str, Reference] | None = None, ppo: bool = True, **fields: Any) -> Task:
    """A task of a registered Gymnasium id of a joint env (``Dict`` observation with ``own``,
    ``MultiDiscrete`` actions, a team reward: a PettingZoo env in :class:`~sb3_gaxnet.PettingZooJointEnv`).

    Its value learners train on ``DummyVecEnv`` copies of ``gym.make(env_id, **env_kwargs)``; it is evaluated
    on returns only (:func:`evaluate_returns`, :class:`EpisodeReturns`); its budgets count joint env steps
    (the defaults: 200 000 steps, an evaluation of 32 episodes every 10 000, 100 final episodes). PS-PPO and
    MAPPO train on its per-agent env (:class:`~sb3_gaxnet.common.agent_vec_env.AgentVecEnv`: each agent observes its ``own``
    features, with the joint ``state`` for MAPPO's critic). Its references are uniformly random play and
    ``references``.

    :param env_id: the Gymnasium id (registered with ``gymnasium.register``)
    :param references: more reference policies, by name
    :param ppo: whether the PPO learners run on it (False: no PPO face)
    :param fields: any other field of :class:`Task` (``target``, ``zoo_fallback``, ``budget`` (default
        :data:`JOINT_BUDGET`), ``smoke`` (default :data:`JOINT_SMOKE`), ``env_options``, ``score_reference``,
        ``return_format``, ``settle_tolerance``, ...)
    """
    return Task(
        env_id=env_id,
        make_config=dict,
        make_env=functools.partial(_joint_vec_env, env_id),
        evaluate=functools.partial(_joint_evaluate, env_id),
        result_type=EpisodeReturns,
        references={"random": Reference("random", functools.partial(_joint_random, env_id)), **(references or {})},
        unit="steps",
        smoke_overrides=(("batch_size", 4), ("buffer_size", 50), ("n_envs", 2)),
        ppo=PPOFace(functools.partial(_joint_ppo_env, env_id), _own_observation_actor, JOINT_PPO_SMOKE) if ppo else None,
        **{"budget": JOINT_BUDGET, "smoke": JOINT_SMOKE, **fields},
    )


#: The env options of the PettingZoo tasks of this package that a study searches (``PettingZooJointEnv``'s).
PETTINGZOO_OPTIONS = {"time_feature": (False, True)}


for _env_id in uav_urllc.JOINT_ENV_IDS:
    register_task(uav_task(_env_id))
register_task(
    joint_env_task(
        SIMPLE_SPREAD_ID,
        references={
            "fixed_assignment": Reference("agent i to landmark i", lambda config, seed, episodes: FixedAssignmentPolicy())
        },
        env_options=PETTINGZOO_OPTIONS,
        score_reference="fixed_assignment",
        # the evaluations' noise about a run's final level: MPE 0.46 to 0.69, LBF 0.02, the UAV task 0.08 to 0.22
        settle_tolerance=2.0,
    )
)
#: LBF's budget: 1 000 000 joint steps (20 000 episodes of 50), evaluated every 50 000.
FORAGING_BUDGET = RunBudget(train=1_000_000, eval_every=50_000, eval_episodes=32, final_episodes=100)
# a coop episode's returns sum to 1 when every food is collected
register_task(
    joint_env_task(
        FORAGING_ID,
        budget=FORAGING_BUDGET,
        env_options=PETTINGZOO_OPTIONS,
        score_reference=1.0,
        return_format="{:.3f}",
        settle_tolerance=0.05,
    )
)
