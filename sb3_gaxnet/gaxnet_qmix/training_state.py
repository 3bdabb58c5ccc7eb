"""What a :class:`~sb3_gaxnet.GAXNetQMIX` learns beyond its networks, as data, for training checkpoints
(:mod:`sb3_gaxnet.common.checkpoints`)."""

from __future__ import annotations

from typing import Any

import torch as th

from sb3_gaxnet.common.value_cache import EpisodeValueCache


class TrainingState:
    """The replay, the counters and the reward transforms' statistics of a GAXNetQMIX, as tensors and numbers."""

    def training_state(self) -> dict[str, Any]:
        """The replayed episodes (not those in progress), the episode, update and target-update counters and each
        reward transform's :meth:`~sb3_gaxnet.common.reward_transforms.RewardTransform.state`."""
        replay = {name: th.as_tensor(value) for name, value in self.replay_buffer.state_arrays().items()}
        counters = {"episodes": self._episode_num, "updates": self._n_updates, "last_target_update": self._last_target_update}
        return {"replay": replay, "counters": counters, "reward_transforms": [t.state() for t in self.reward_transforms]}

    def load_training_state(self, state: dict[str, Any]) -> None:
        """Take back a :meth:`training_state` (of a model built with the same arguments).

        :raises ValueError: the replay or the reward transforms do not fit this model's
        """
        self.replay_buffer.load_state_arrays({name: value.numpy() for name, value in state["replay"].items()})
        transforms = state["reward_transforms"]
        if len(transforms) != len(self.reward_transforms):
            raise ValueError(f"the saved state has {len(transforms)} reward transforms, the model {self.reward_transforms}")
        for transform, saved in zip(self.reward_transforms, transforms):
            transform.load_state(saved)
        counters = state["counters"]
        self._episode_num, self._n_updates = counters["episodes"], counters["updates"]
        self._last_target_update = counters["last_target_update"]
        self.target_value_cache = EpisodeValueCache()  # nothing kept is known to match the replay put back
