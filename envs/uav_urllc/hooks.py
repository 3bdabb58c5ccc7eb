"""What the task's faces tell the learners that ask: its training metrics, a shaping potential, a
training cost and the episode length (attributes read by ``GAXNetQMIX`` through ``env.get_attr``)."""

from __future__ import annotations

from uav_urllc.callbacks import URLLCMetricsCallback
from uav_urllc.config import UAVURLLCConfig
from uav_urllc.shaping import CollisionCost, DistancePotential


class LearnerHooks:
    """Mixed into the Gymnasium and SB3 faces; ``config`` is the face's task."""

    config: UAVURLLCConfig
    #: The task's training metrics, for the algorithms that ask an env for its callbacks (GAXNetQMIX).
    episode_metrics_callback = URLLCMetricsCallback

    @property
    def shaping_potential(self) -> DistancePotential:
        """The task's potential for shaping a learner's training reward (:mod:`uav_urllc.shaping`)."""
        return DistancePotential(self.config)

    @property
    def training_cost(self) -> CollisionCost:
        """The task's collisions as a cost a learner may charge more in training (:mod:`uav_urllc.shaping`)."""
        return CollisionCost(self.config)

    @property
    def max_episode_steps(self) -> int:
        """The episode length T, in slots."""
        return self.config.episode_length
