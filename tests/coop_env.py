"""A tiny cooperative PettingZoo env for the tests: agents must learn to pick distinct actions."""

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv


class DistinctChoiceEnv(ParallelEnv):
    """N agents, N actions, ``max_cycles`` steps. The team reward of a step is the fraction of
    distinct actions chosen, so the best return is ``max_cycles`` (every agent a different action)
    and uniformly random play scores about 0.70 per step for N = 3. Observations are the
    normalised step count and a one-hot of the agent's previous action, so agents must coordinate
    by convention, not by what they see of each other.
    """

    metadata = {"name": "distinct_choice_v0", "render_modes": []}

    def __init__(self, n_agents: int = 3, max_cycles: int = 5, with_action_mask: bool = False):
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self.max_cycles, self.with_action_mask = max_cycles, with_action_mask
        obs = spaces.Box(0.0, 1.0, (1 + n_agents,), np.float32)
        if with_action_mask:
            obs = spaces.Dict({"observation": obs, "action_mask": spaces.Box(0, 1, (n_agents,), np.int8)})
        self._obs_space, self._act_space = obs, spaces.Discrete(n_agents)
        self.state_space = spaces.Box(0.0, 1.0, (1,), np.float32)

    def observation_space(self, agent):
        return self._obs_space

    def action_space(self, agent):
        return self._act_space

    def _observe(self, last_actions):
        n = len(self.possible_agents)
        out = {}
        for i, agent in enumerate(self.possible_agents):
            x = np.zeros(1 + n, np.float32)
            x[0] = self.t / self.max_cycles
            if last_actions is not None:
                x[1 + last_actions[i]] = 1.0
            if self.with_action_mask:
                mask = np.ones(n, np.int8)
                mask[-1] = 0 if i == 0 else 1  # agent 0 may never take the last action
                out[agent] = {"observation": x, "action_mask": mask}
            else:
                out[agent] = x
        return out

    def state(self):
        return np.array([self.t / self.max_cycles], np.float32)

    def reset(self, seed=None, options=None):
        self.t = 0
        self.agents = self.possible_agents[:]
        return self._observe(None), {agent: {} for agent in self.agents}

    def step(self, actions):
        chosen = [int(actions[agent]) for agent in self.possible_agents]
        self.t += 1
        reward = len(set(chosen)) / len(chosen)
        done = self.t >= self.max_cycles
        observations = self._observe(chosen)
        rewards = dict.fromkeys(self.agents, reward)
        terminations = dict.fromkeys(self.agents, False)
        truncations = dict.fromkeys(self.agents, done)
        infos = {agent: {} for agent in self.agents}
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos
