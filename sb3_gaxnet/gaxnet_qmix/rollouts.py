"""Acting and collecting of :class:`~sb3_gaxnet.GAXNetQMIX`: the recurrent epsilon-greedy rollout of every env,
stored as whole episodes in the episode replay."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.type_aliases import MaybeCallback, RolloutReturn, TrainFreq
from stable_baselines3.common.utils import should_collect_more_steps
from stable_baselines3.common.vec_env import VecEnv

from sb3_gaxnet.common.buffers import EpisodeReplayBuffer, step_agent_rewards
from sb3_gaxnet.common.callbacks import declared_callbacks


class RolloutCollection:
    """The acting half of :class:`~sb3_gaxnet.GAXNetQMIX` (a mixin of its ``OffPolicyAlgorithm``)."""

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, BaseCallback]:
        resets_env = reset_num_timesteps or self._last_obs is None
        total_timesteps, callback = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        if resets_env:
            self.replay_buffer.discard_in_progress()
            self._rnn_state = None
        if reset_num_timesteps:
            self._last_target_update = 0  # (a model loaded to go on training keeps its target-update clock)
        return total_timesteps, callback

    def prepare_learn(
        self, total_timesteps: int, callback: MaybeCallback, reset_num_timesteps: bool, tb_log_name: str, progress_bar: bool
    ) -> tuple[int, BaseCallback]:
        """What ``learn`` does before its loop (SB3's ``_setup_learn``): for a loop of one's own, such as
        :class:`sb3_gaxnet.Population`'s. Returns the total timesteps and the callback."""
        return self._setup_learn(total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar)

    def _init_callback(self, callback: MaybeCallback, progress_bar: bool = False) -> BaseCallback:
        """SB3's callback setup, with the callbacks the env declares (its task metrics) run first."""
        declared = declared_callbacks(self.env)
        if declared:
            given = callback if isinstance(callback, list) else [] if callback is None else [callback]
            callback = [*declared, *given]
        return super()._init_callback(callback, progress_bar)

    def collect_rollouts(
        self,
        env: VecEnv,
        callback: BaseCallback,
        train_freq: TrainFreq,
        replay_buffer: ReplayBuffer,
        action_noise: ActionNoise | None = None,
        learning_starts: int = 0,
        log_interval: int | None = None,
    ) -> RolloutReturn:
        """Step all environments with the recurrent policy and store whole episodes."""
        buffer: EpisodeReplayBuffer = replay_buffer  # type: ignore[assignment]
        self.policy.set_training_mode(False)
        n_steps, n_episodes = 0, 0
        callback.on_rollout_start()
        while should_collect_more_steps(train_freq, n_steps, n_episodes):
            epsilon = 1.0 if self.num_timesteps < learning_starts else self.exploration_rate
            actions, self._rnn_state = self.policy.act(self._last_obs, self._rnn_state, self._last_episode_starts, epsilon)
            new_obs, rewards, dones, infos = env.step(actions)
            self.num_timesteps += env.num_envs
            for transform in self.learning_rule.transforms:  # (those with running statistics of the reward)
                transform.observe(rewards)
            n_steps += 1

            callback.update_locals(locals())
            if not callback.on_step():
                return RolloutReturn(n_steps * env.num_envs, n_episodes, continue_training=False)

            self._update_info_buffer(infos, dones)
            # A VecEnv auto-resets finished envs: new_obs[i] is already the first observation of the
            # next episode, and the last one of the finished episode is in infos[i]. Store that one,
            # on a copy, so that the targets of the final step bootstrap from the right observation.
            next_obs = {key: np.array(value, copy=True) for key, value in new_obs.items()}
            for i in np.flatnonzero(dones):
                for key, value in infos[i]["terminal_observation"].items():
                    next_obs[key][i] = value
            # An episode cut by the time limit is done but not terminated: its last target bootstraps.
            truncated = np.array([info.get("TimeLimit.truncated", False) for info in infos])
            agent_rewards = step_agent_rewards(infos) if buffer.agent_rewards is not None else None
            buffer.add(self._last_obs, next_obs, actions, rewards, dones & ~truncated, dones, agent_rewards)  # type: ignore[arg-type]
            self._last_obs = new_obs  # type: ignore[assignment]
            self._last_episode_starts = dones

            self._update_current_progress_remaining(self.num_timesteps, self._total_timesteps)
            self._on_step()
            for _ in np.flatnonzero(dones):
                n_episodes += 1
                self._episode_num += 1
                if log_interval is not None and self._episode_num % log_interval == 0:
                    self.dump_logs()
        callback.on_rollout_end()
        return RolloutReturn(n_steps * env.num_envs, n_episodes, continue_training=True)

    def _on_step(self) -> None:
        # epsilon falls over a fraction of the run, or over exploration_steps env steps whatever the run's length
        steps = self.exploration_steps
        progress_remaining = self._current_progress_remaining if steps is None else 1.0 - self.num_timesteps / steps
        self.exploration_rate = self.exploration_schedule(max(progress_remaining, 0.0))
        self.logger.record("rollout/exploration_rate", self.exploration_rate)
