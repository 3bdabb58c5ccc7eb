"""Episode replay buffer for recurrent multi-agent Q-learning (PyMARL's, in SB3's shape)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces

from sb3_gaxnet.common.spaces import other_agents

#: Observation keys that a joint env may declare as views of ``own`` (its ``own_views`` attribute):
#: ``others[n, j] == own[m]`` for agent n's j-th other agent m, and ``state == own.ravel()``.
OWN_VIEWS = ("others", "state")


class EpisodeBatch(NamedTuple):
    """``batch_size`` whole episodes padded to T steps (T + 1 observation rows).

    ``observations[key]``: ``(B, T + 1, ...)``, row t the observation before step t, row T' the
    final observation of an episode of length T'; ``actions (B, T, N)``; ``rewards``, ``terminated``
    and ``mask`` (1 on real steps, 0 on padding): ``(B, T, 1)``; ``agent_rewards`` ``(B, T, N)``, each
    agent's part of the reward, where the buffer stores them.
    """

    observations: dict[str, th.Tensor]
    actions: th.Tensor
    rewards: th.Tensor
    terminated: th.Tensor
    mask: th.Tensor
    indices: np.ndarray | None = None  #: the episodes' slots in the buffer
    weights: th.Tensor | None = None  #: ``(B, 1, 1)`` importance-sampling weights (prioritised replay only)
    agent_rewards: th.Tensor | None = None  #: ``(B, T, N)`` (buffers with ``agent_rewards=True`` only)


class EpisodeReplayBuffer:
    """Replay memory of whole episodes, preallocated; capacity and batches count episodes.

    Steps arrive batched over ``n_envs`` environments (:meth:`add`); an environment's episode is
    stored when it ends, and the oldest episode is overwritten once the buffer is full.

    :param buffer_size: capacity in episodes
    :param observation_space: the joint ``Dict`` observation space
    :param action_space: ``MultiDiscrete([A] * N)``
    :param max_episode_steps: the longest episode T (rows are T + 1 observations)
    :param n_envs: environments stepping in parallel
    :param device: where sampled batches go
    :param own_views: keys of :data:`OWN_VIEWS` that the env builds from ``own`` (e.g.
        :class:`~sb3_gaxnet.PettingZooJointEnv` with ``share_observations=True``): they are not
        stored but rebuilt from ``own`` when a batch is sampled, so that each agent's observation
        is stored once, not N times; every step is checked to match
    :param agent_rewards: also store each agent's part of the reward (:meth:`add`'s ``agent_rewards``)
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Dict,
        action_space: spaces.MultiDiscrete,
        max_episode_steps: int,
        n_envs: int = 1,
        device: th.device | str = "cpu",
        own_views: tuple[str, ...] = (),
        agent_rewards: bool = False,
    ) -> None:
        unknown = sorted(set(own_views) - set(OWN_VIEWS))
        if unknown:
            raise ValueError(f"own_views must be among {OWN_VIEWS}, got {unknown}")
        if buffer_size < 1:
            raise ValueError(f"buffer_size must be >= 1 episode, got {buffer_size}")
        if buffer_size < n_envs:
            raise ValueError(f"buffer_size must hold at least n_envs={n_envs} episodes, got {buffer_size}")
        self.buffer_size, self.max_episode_steps = buffer_size, max_episode_steps
        self.device = th.device(device)
        self.obs_shapes = {key: space.shape for key, space in observation_space.spaces.items()}
        self.n_agents = len(action_space.nvec)
        self.own_views = tuple(key for key in OWN_VIEWS if key in own_views)
        self._others = other_agents(self.n_agents)
        self._others_tensor = th.as_tensor(self._others, device=self.device)
        stored = {key: shape for key, shape in self.obs_shapes.items() if key not in self.own_views}
        steps = max_episode_steps
        self.observations = {key: np.zeros((buffer_size, steps + 1, *shape), np.float32) for key, shape in stored.items()}
        self.actions = np.zeros((buffer_size, steps, self.n_agents), np.int64)
        self.rewards = np.zeros((buffer_size, steps), np.float32)
        self.terminated = np.zeros((buffer_size, steps), np.float32)
        self.agent_rewards = np.zeros((buffer_size, steps, self.n_agents), np.float32) if agent_rewards else None
        self.lengths = np.zeros(buffer_size, np.int64)
        self.writes = np.zeros(buffer_size, np.int64)  #: how many episodes each slot has held (see EpisodeValueCache)
        self.pos, self.full = 0, False
        self.set_n_envs(n_envs)

    def set_n_envs(self, n_envs: int) -> None:
        """Step ``n_envs`` environments in parallel from now on; the episodes in progress are dropped."""
        if not 1 <= n_envs <= self.buffer_size:
            raise ValueError(f"n_envs must be in [1, buffer_size={self.buffer_size}], got {n_envs}")
        self.n_envs, steps = n_envs, self.max_episode_steps
        self._obs = {
            key: np.zeros((n_envs, steps + 1, *value.shape[2:]), np.float32) for key, value in self.observations.items()
        }
        self._actions = np.zeros((n_envs, steps, self.n_agents), np.int64)
        self._rewards = np.zeros((n_envs, steps), np.float32)
        self._terminated = np.zeros((n_envs, steps), np.float32)
        self._agent_rewards = None if self.agent_rewards is None else np.zeros((n_envs, steps, self.n_agents), np.float32)
        self._t = np.zeros(n_envs, np.int64)

    def mismatch(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.MultiDiscrete,
        own_views: tuple[str, ...] = (),
        agent_rewards: bool = False,
    ) -> str | None:
        """Why this buffer cannot store episodes of an env with these spaces and views (other shapes, another number
        of agents, other views, no agent rewards where ``agent_rewards`` is asked), or None where it can."""
        shapes = {key: space.shape for key, space in observation_space.spaces.items()}
        views = tuple(key for key in OWN_VIEWS if key in own_views)
        if shapes != self.obs_shapes or len(action_space.nvec) != self.n_agents:
            return (
                f"it holds episodes of {self.n_agents} agents with observation shapes {self.obs_shapes}, not "
                f"{len(action_space.nvec)} agents and {shapes}"
            )
        if views != self.own_views:
            return f"it rebuilds the views {self.own_views} of 'own', not {views}"
        if agent_rewards and self.agent_rewards is None:
            return "it holds no agent rewards"
        return None

    def __setstate__(self, state: dict) -> None:
        """Unpickle, also a buffer saved before it could store agent rewards or counted its writes."""
        writes = np.ones(len(state["lengths"]), np.int64)
        self.__dict__.update({"agent_rewards": None, "_agent_rewards": None, "writes": writes, **state})

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The stored episodes and the write position, as arrays (only the slots in use), for a checkpoint that is data
        (:mod:`sb3_gaxnet.common.checkpoints`); the episodes in progress are not part of it. :meth:`load_state_arrays`
        puts them back."""
        arrays = {name: value[: self.n_episodes] for name, value in self._state_targets().items()}
        return {**arrays, "position": np.array([self.pos, self.full])}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        """Replace the stored episodes by those of :meth:`state_arrays` (of a buffer built with the same arguments);
        the episodes in progress are dropped.

        :raises ValueError: an array is missing, extra or of another shape than this buffer stores
        """
        pos, full = (int(value) for value in arrays["position"])
        used = self.buffer_size if full else pos
        targets = self._state_targets()
        if set(arrays) - {"position"} != set(targets):
            raise ValueError(f"the saved replay holds {sorted(arrays)}, this buffer stores {sorted([*targets, 'position'])}")
        for name, target in targets.items():
            value = np.asarray(arrays[name])
            if value.shape != (used, *target.shape[1:]):
                raise ValueError(f"the saved replay's {name!r} has shape {value.shape}, expected {(used, *target.shape[1:])}")
            target[:used] = value
        self.pos, self.full = pos, bool(full)
        self.discard_in_progress()

    def _state_targets(self) -> dict[str, np.ndarray]:
        """The arrays :meth:`state_arrays` saves, whole, by name (their first ``n_episodes`` slots are saved)."""
        targets = {f"observations.{key}": value for key, value in self.observations.items()}
        targets.update(actions=self.actions, rewards=self.rewards, terminated=self.terminated)
        targets.update(lengths=self.lengths, writes=self.writes)
        if self.agent_rewards is not None:
            targets["agent_rewards"] = self.agent_rewards
        return targets

    def _check_finite(self, values: dict[str, np.ndarray | None]) -> None:
        """Raise if a reward or an observation is NaN or infinite (it would turn the networks' weights NaN)."""
        for name, value in values.items():
            if value is None:
                continue
            finite = np.isfinite(np.asarray(value, dtype=np.float64).reshape(self.n_envs, -1)).all(axis=1)
            if not finite.all():
                env = int(np.flatnonzero(~finite)[0])
                shown = f" ({np.asarray(value)[env].tolist()})" if np.size(value) <= 2 * self.n_envs * self.n_agents else ""
                raise ValueError(
                    f"env {env} gave a non-finite {name} at step {int(self._t[env])} of its episode{shown}; the replay "
                    "takes finite rewards and observations only"
                )

    def _check_views(self, obs: dict[str, np.ndarray]) -> None:
        """Raise if an observation declared a view of ``own`` is not one (the env's ``own_views`` is wrong)."""
        if not self.own_views:
            return
        own = np.asarray(obs["own"])
        for key in self.own_views:
            rebuilt = own[:, self._others] if key == "others" else own.reshape(own.shape[0], -1)
            if not np.array_equal(np.asarray(obs[key], dtype=np.float32), rebuilt.astype(np.float32)):
                raise ValueError(
                    f"the env declares {key!r} a view of 'own' (own_views={self.own_views}) but its {key!r} differs "
                    "from the one rebuilt from 'own'; fix the env's own_views attribute"
                )

    @property
    def n_episodes(self) -> int:
        """Number of complete episodes stored."""
        return self.buffer_size if self.full else self.pos

    def size(self) -> int:
        return self.n_episodes

    def discard_in_progress(self) -> None:
        """Forget the episodes in progress (after the environments were reset from outside)."""
        self._t[:] = 0

    def add(
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        actions: np.ndarray,
        rewards: np.ndarray,
        terminated: np.ndarray,
        dones: np.ndarray,
        agent_rewards: np.ndarray | None = None,
    ) -> None:
        """Record one step of every environment.

        :param obs: observations before the step, ``(n_envs, ...)`` per key
        :param next_obs: observations after it (the final observation where the episode ended)
        :param actions: ``(n_envs, N)``
        :param rewards: ``(n_envs,)``
        :param terminated: true termination (not a time limit), ``(n_envs,)``
        :param dones: the episode ended (terminated or truncated), ``(n_envs,)``
        :param agent_rewards: each agent's part of the reward, ``(n_envs, N)``: needed by a buffer that stores them
        """
        envs, t = np.arange(self.n_envs), self._t
        if np.any(t >= self.max_episode_steps):
            raise ValueError(
                f"an episode ran past max_episode_steps={self.max_episode_steps}; give the env a time limit "
                "(or a max_episode_steps attribute) that matches its longest episode"
            )
        self._check_finite(
            {
                "reward": rewards,
                "agent_rewards": agent_rewards,
                **{f"observation {key!r}": obs[key] for key in obs},
                **{f"next observation {key!r}": next_obs[key] for key in next_obs},
            }
        )
        self._check_views(obs)
        for key in self._obs:
            self._obs[key][envs, t] = obs[key]
        self._actions[envs, t] = actions
        self._rewards[envs, t] = rewards
        self._terminated[envs, t] = terminated
        if self._agent_rewards is not None:
            if agent_rewards is None or np.shape(agent_rewards) != (self.n_envs, self.n_agents):
                given = None if agent_rewards is None else np.shape(agent_rewards)
                raise ValueError(
                    f"this buffer stores agent rewards: add() needs them, shape {(self.n_envs, self.n_agents)}, got {given}"
                )
            self._agent_rewards[envs, t] = agent_rewards
        self._t += 1
        done = np.flatnonzero(dones)
        if done.size:
            for key in self._obs:
                self._obs[key][done, self._t[done]] = np.asarray(next_obs[key])[done]
            self._store(done)

    def _store(self, envs: np.ndarray) -> None:
        slots = (self.pos + np.arange(envs.size)) % self.buffer_size
        lengths = self._t[envs]
        rows = np.arange(self.max_episode_steps + 1)
        keep_obs = (rows[None, :] <= lengths[:, None]).astype(np.float32)  # zero the padding rows
        keep = keep_obs[:, :-1]
        for key in self.observations:
            shape = (envs.size, self.max_episode_steps + 1) + (1,) * len(self.obs_shapes[key])
            self.observations[key][slots] = self._obs[key][envs] * keep_obs.reshape(shape)
        self.actions[slots] = self._actions[envs] * keep[..., None].astype(np.int64)
        self.rewards[slots] = self._rewards[envs] * keep
        self.terminated[slots] = self._terminated[envs] * keep
        if self.agent_rewards is not None:
            self.agent_rewards[slots] = self._agent_rewards[envs] * keep[..., None]
        self.lengths[slots] = lengths
        self.writes[slots] += 1
        self._t[envs] = 0
        self.full = self.full or self.pos + envs.size >= self.buffer_size
        self.pos = (self.pos + envs.size) % self.buffer_size

    def sample(self, batch_size: int, progress: float = 0.0) -> EpisodeBatch:
        """``batch_size`` distinct episodes, uniformly, trimmed to the longest one among them.

        :param progress: the fraction of the training run done, in [0, 1] (unused here; a prioritised buffer
            anneals its importance sampling with it)
        """
        self._check_batch(batch_size)
        return self.batch_at(np.random.choice(self.n_episodes, batch_size, replace=False))

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Nothing: uniform replay has no priorities (:class:`PrioritizedEpisodeReplayBuffer` sets them)."""

    def _check_batch(self, batch_size: int) -> None:
        if batch_size > self.n_episodes:
            raise ValueError(f"cannot sample {batch_size} episodes from a buffer holding {self.n_episodes}")

    def batch_at(self, index: np.ndarray, weights: np.ndarray | None = None) -> EpisodeBatch:
        """The stored episodes at ``index`` as a batch, trimmed to the longest one among them (``weights``: their
        importance-sampling weights, if any)."""
        steps = int(self.lengths[index].max())
        to_tensor = lambda array: th.as_tensor(array, device=self.device)  # noqa: E731
        mask = (np.arange(steps)[None, :] < self.lengths[index, None]).astype(np.float32)
        observations = {key: to_tensor(value[index, : steps + 1]) for key, value in self.observations.items()}
        own = observations["own"]  # (B, T + 1, N, D)
        if "others" in self.own_views:
            observations["others"] = own[:, :, self._others_tensor]
        if "state" in self.own_views:
            observations["state"] = own.flatten(start_dim=2)
        return EpisodeBatch(
            observations={key: observations[key] for key in self.obs_shapes},
            actions=to_tensor(self.actions[index, :steps]),
            rewards=to_tensor(self.rewards[index, :steps, None]),
            terminated=to_tensor(self.terminated[index, :steps, None]),
            mask=to_tensor(mask[..., None]),
            indices=index,
            weights=None if weights is None else to_tensor(weights.astype(np.float32).reshape(-1, 1, 1)),
            agent_rewards=None if self.agent_rewards is None else to_tensor(self.agent_rewards[index, :steps]),
        )


class PrioritizedEpisodeReplayBuffer(EpisodeReplayBuffer):
    """Prioritised replay of whole episodes (Schaul et al. 2016, https://arxiv.org/abs/1511.05952; per
    episode, as pymarl2 does): episode i is drawn with probability p_i^alpha / sum_j p_j^alpha, and its
    importance-sampling weight is (n P(i))^-beta, divided by the largest weight of the batch.

    A new episode gets the largest priority seen so far, so that it is replayed at least once soon;
    :meth:`update_priorities` sets the priorities of sampled episodes (the learner passes the mean
    absolute TD error of each episode).

    The other parameters are :class:`EpisodeReplayBuffer`'s.

    :param alpha: how much priorities count (0: uniform)
    :param beta: the importance-sampling exponent at the start of training; it rises linearly to 1 (full
        correction) over the run (:meth:`sample`'s ``progress``)
    :param priority_eps: added to every priority, so that every episode can be drawn
    """

    def __init__(self, *args, alpha: float = 0.6, beta: float = 0.4, priority_eps: float = 1e-3, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        for name, value in (("alpha", alpha), ("beta", beta)):
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        self.alpha, self.beta, self.priority_eps = alpha, beta, priority_eps
        self.priorities = np.zeros(self.buffer_size, np.float64)
        self.max_priority = 1.0

    def __setstate__(self, state: dict) -> None:
        """Unpickle, also a buffer saved before it held its importance-sampling exponent (the old default)."""
        super().__setstate__({"beta": 0.4, **state})

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {**super().state_arrays(), "max_priority": np.array(self.max_priority)}

    def load_state_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        arrays = dict(arrays)
        if "max_priority" not in arrays:
            raise ValueError("the saved replay has no 'max_priority': it is not a prioritised buffer's")
        max_priority = float(arrays.pop("max_priority"))
        super().load_state_arrays(arrays)
        self.max_priority = max_priority

    def _state_targets(self) -> dict[str, np.ndarray]:
        return {**super()._state_targets(), "priorities": self.priorities}

    def _store(self, envs: np.ndarray) -> None:
        slots = (self.pos + np.arange(envs.size)) % self.buffer_size
        super()._store(envs)
        self.priorities[slots] = self.max_priority

    def probabilities(self) -> np.ndarray:
        """The sampling probability of each stored episode."""
        scaled = self.priorities[: self.n_episodes] ** self.alpha
        return scaled / scaled.sum()

    def sample(self, batch_size: int, progress: float = 0.0) -> EpisodeBatch:
        """``batch_size`` distinct episodes drawn by priority, with importance-sampling ``weights``.

        :param progress: the fraction of the training run done, in [0, 1]: the importance-sampling exponent is
            ``beta + (1 - beta) * progress`` (1 corrects the bias fully)
        """
        self._check_batch(batch_size)
        beta = self.beta + (1.0 - self.beta) * progress
        probabilities = self.probabilities()
        index = np.random.choice(self.n_episodes, batch_size, replace=False, p=probabilities)
        weights = (self.n_episodes * probabilities[index]) ** (-beta)
        return self.batch_at(index, weights / weights.max())

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set the priorities of the episodes at ``indices`` (e.g. their mean absolute TD errors)."""
        priorities = np.asarray(priorities, dtype=np.float64) + self.priority_eps
        if priorities.shape != np.shape(indices) or not np.all(np.isfinite(priorities)):
            raise ValueError(f"need one finite priority per index, got {priorities} for {indices}")
        self.priorities[indices] = priorities
        self.max_priority = max(self.max_priority, float(priorities.max()))


#: The replay buffers by name (``replay_buffer_class`` may name one, as a Zoo file does).
REPLAY_BUFFERS: dict[str, type[EpisodeReplayBuffer]] = {
    "EpisodeReplayBuffer": EpisodeReplayBuffer,
    "PrioritizedEpisodeReplayBuffer": PrioritizedEpisodeReplayBuffer,
}


def step_agent_rewards(infos: list[dict]) -> np.ndarray:
    """The ``"agent_rewards"`` of every env's step info, ``(n_envs, N)``, or a clear error where they are missing."""
    missing = [i for i, info in enumerate(infos) if "agent_rewards" not in info]
    if missing:
        raise ValueError(
            f"agent_td_coef > 0 needs each agent's part of the reward in the step infos ('agent_rewards', (N,)); the infos "
            f"of envs {missing} have none (the UAV task and PettingZooJointEnv give them)"
        )
    return np.stack([np.asarray(info["agent_rewards"], dtype=np.float32) for info in infos])
