"""Named recurrent states of the agent networks (as sb3-contrib's ``RNNStates``).

Every field is batched ``(batch, agents, width)``. A field a network does not use has width 0,
so that each network has one state type whatever its options. The same types carry torch tensors
inside the networks and numpy arrays through ``predict``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch as th

Array = th.Tensor | np.ndarray


class AttentionState(NamedTuple):
    """State of an attention agent network (GAXNet, attention without exchange)."""

    hidden: Array  #: z, the GRU state: (B, n, hidden_dim)
    sent: Array  #: wbar of the last step, what each agent sent its j-th other agent: (B, n, N-1); width 0 without exchange


class RNNState(NamedTuple):
    """State of the RNN agent network (PyMARL's QMIX agent)."""

    hidden: Array  #: the GRU state: (B, n, hidden_dim)
    last_action: Array  #: one-hot of the last action: (B, n, A); width 0 with ``last_action=False``


AgentState = AttentionState | RNNState
