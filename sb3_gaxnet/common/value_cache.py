"""Kept target values: what a network that changes rarely computes from stored episodes, reused."""

from __future__ import annotations

import math
import weakref

import numpy as np
import torch as th
from torch import nn

from sb3_gaxnet.common.buffers import EpisodeBatch, EpisodeReplayBuffer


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
