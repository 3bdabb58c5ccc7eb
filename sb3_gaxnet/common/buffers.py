"""Episode replay buffer for recurrent multi-agent Q-learning (PyMARL's, in SB3's shape)."""

from __future__ import annotations

import math
import weakref
from typing import NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from torch import nn

from uav_urllc.spaces import other_agents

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
        self.buffer_size, self.max_episode_steps, self.n_envs = buffer_size, max_episode_steps, n_envs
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
        # Episodes in progress, one per environment.
        self._obs = {key: np.zeros((n_envs, steps + 1, *shape), np.float32) for key, shape in stored.items()}
        self._actions = np.zeros((n_envs, steps, self.n_agents), np.int64)
        self._rewards = np.zeros((n_envs, steps), np.float32)
        self._terminated = np.zeros((n_envs, steps), np.float32)
        self._agent_rewards = np.zeros((n_envs, steps, self.n_agents), np.float32) if agent_rewards else None
        self._t = np.zeros(n_envs, np.int64)

    def fits(
        self,
        observation_space: spaces.Dict,
        action_space: spaces.MultiDiscrete,
        own_views: tuple[str, ...] = (),
        agent_rewards: bool = False,
    ) -> bool:
        """Whether this buffer stores episodes of an env with these spaces and views (same shapes, same number of
        agents), with each agent's reward where ``agent_rewards``."""
        shapes = {key: space.shape for key, space in observation_space.spaces.items()}
        views = tuple(key for key in OWN_VIEWS if key in own_views)
        same = shapes == self.obs_shapes and len(action_space.nvec) == self.n_agents and views == self.own_views
        return same and (self.agent_rewards is not None or not agent_rewards)

    def __setstate__(self, state: dict) -> None:
        """Unpickle, also a buffer saved before it could store agent rewards or counted its writes."""
        writes = np.ones(len(state["lengths"]), np.int64)
        self.__dict__.update({"agent_rewards": None, "_agent_rewards": None, "writes": writes, **state})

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

    def sample(self, batch_size: int) -> EpisodeBatch:
        """``batch_size`` distinct episodes, uniformly, trimmed to the longest one among them."""
        self._check_batch(batch_size)
        return self._batch(np.random.choice(self.n_episodes, batch_size, replace=False))

    def _check_batch(self, batch_size: int) -> None:
        if batch_size > self.n_episodes:
            raise ValueError(f"cannot sample {batch_size} episodes from a buffer holding {self.n_episodes}")

    def _batch(self, index: np.ndarray, weights: np.ndarray | None = None) -> EpisodeBatch:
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
    :param priority_eps: added to every priority, so that every episode can be drawn
    """

    def __init__(self, *args, alpha: float = 0.6, priority_eps: float = 1e-3, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f"alpha must be in [0, 1], got {alpha}")
        self.alpha, self.priority_eps = alpha, priority_eps
        self.priorities = np.zeros(self.buffer_size, np.float64)
        self.max_priority = 1.0

    def _store(self, envs: np.ndarray) -> None:
        slots = (self.pos + np.arange(envs.size)) % self.buffer_size
        super()._store(envs)
        self.priorities[slots] = self.max_priority

    def probabilities(self) -> np.ndarray:
        """The sampling probability of each stored episode."""
        scaled = self.priorities[: self.n_episodes] ** self.alpha
        return scaled / scaled.sum()

    def sample(self, batch_size: int, beta: float = 1.0) -> EpisodeBatch:
        """``batch_size`` distinct episodes drawn by priority, with importance-sampling ``weights``.

        :param beta: the importance-sampling exponent (1 corrects the bias fully)
        """
        self._check_batch(batch_size)
        probabilities = self.probabilities()
        index = np.random.choice(self.n_episodes, batch_size, replace=False, p=probabilities)
        weights = (self.n_episodes * probabilities[index]) ** (-beta)
        return self._batch(index, weights / weights.max())

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set the priorities of the episodes at ``indices`` (e.g. their mean absolute TD errors)."""
        priorities = np.asarray(priorities, dtype=np.float64) + self.priority_eps
        if priorities.shape != np.shape(indices) or not np.all(np.isfinite(priorities)):
            raise ValueError(f"need one finite priority per index, got {priorities} for {indices}")
        self.priorities[indices] = priorities
        self.max_priority = max(self.max_priority, float(priorities.max()))


class EpisodeValueCache:
    """What a network that changes rarely (the target network) computes from stored episodes, kept per buffer
    slot and reused while neither the network nor the slot's episode changes.

    Between two target updates the target network is fixed, and a batch's episodes are mostly episodes an
    earlier batch already drew: :meth:`unroll` runs the network only over the episodes of a batch it has not
    seen since the network last changed (about a fifth of them with this package's settings) and gathers the
    rest. An entry is valid while the slot's write count (:attr:`EpisodeReplayBuffer.writes`) and the
    network's parameters (compared whole with those it was computed with, so that any change counts: a
    target update, ``load_state_dict``, an edit by hand) are unchanged. Above :attr:`max_bytes` (a large buffer
    of many agents) nothing is kept and every call runs the network.
    """

    max_bytes = 256 * 2**20

    def __init__(self) -> None:
        self._values: th.Tensor | None = None  # (buffer_size, T + 1, ...): each slot's entry
        self._writes: np.ndarray | None = None  # each slot's write count when its entry was computed (-1: none)
        self._buffer: weakref.ref | None = None
        self._weights: th.Tensor | None = None  # the network's parameters, flat, when the entries were computed

    def __getstate__(self) -> dict:
        return {}  # nothing kept survives a copy or a pickle: it is rebuilt from the next batches

    def __setstate__(self, state: dict) -> None:
        self.__init__()

    def unroll(self, network: nn.Module, buffer: EpisodeReplayBuffer, batch: EpisodeBatch) -> th.Tensor:
        """``network.unroll(batch.observations, batch.actions)``, from the kept entries where they are valid."""
        obs, actions, index = batch.observations, batch.actions, batch.indices
        if index is None:  # not a batch of the buffer's episodes
            return network.unroll(obs, actions)
        weights = th.cat([parameter.detach().reshape(-1) for parameter in network.parameters()])
        same_buffer = self._buffer is not None and self._buffer() is buffer
        if not same_buffer or self._weights is None or not th.equal(weights, self._weights):
            # another buffer or other weights (a target update): nothing kept is valid
            self._buffer, self._weights, self._values = weakref.ref(buffer), weights, None
        if self._values is not None and self._values.numel() * self._values.element_size() > self.max_bytes:
            self._values = None  # the limit was lowered since
        kept = self._values is not None  # (a table made for this network and buffer)
        stale = np.flatnonzero(self._writes[index] != buffer.writes[index]) if kept else np.arange(len(index))
        if stale.size == len(index):
            computed = network.unroll(obs, actions)
        elif stale.size:
            rows = th.as_tensor(stale, device=actions.device)
            computed = network.unroll({key: value[rows] for key, value in obs.items()}, actions[rows])
        if stale.size:
            if not kept and not self._make_room(buffer, computed):
                return computed  # (the whole batch)
            self._values[th.as_tensor(index[stale], device=actions.device), : computed.shape[1]] = computed
            self._writes[index[stale]] = buffer.writes[index[stale]]
        return self._values[th.as_tensor(index, device=actions.device), : actions.shape[1] + 1]

    def _make_room(self, buffer: EpisodeReplayBuffer, computed: th.Tensor) -> bool:
        """Make the table, an entry per slot shaped like ``computed``'s (the whole batch), with nothing kept yet;
        whether it fits."""
        shape = (buffer.buffer_size, buffer.max_episode_steps + 1, *computed.shape[2:])
        if math.prod(shape) * computed.element_size() > self.max_bytes:
            return False
        self._values = computed.new_zeros(shape)
        self._writes = np.full(buffer.buffer_size, -1, np.int64)
        return True
