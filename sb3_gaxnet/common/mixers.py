"""Value mixers: from per-agent utilities Q_n to a joint Q_tot (centralised training only)."""

from __future__ import annotations

import torch as th
from torch import nn
from torch.nn import functional as F

MIXERS = ("qmix", "vdn", None)


class QMixer(nn.Module):
    """PyMARL's monotonic QMIX mixer (Rashid et al. 2018, https://arxiv.org/abs/1803.11485).

    Hypernetworks read the global state s: W1 = ``abs(Linear(s, H) -> ReLU -> Linear(H, N E))``,
    b1 = Linear(s, E), W2 = ``abs(Linear(s, H) -> ReLU -> Linear(H, E))``, V(s) = Linear(s, E) -> ReLU -> Linear(E, 1);
    Q_tot = ELU(Q W1 + b1) W2 + V(s). The absolute values make dQ_tot / dQ_n >= 0 for every n.

    :param n_agents: N
    :param state_dim: size of the global state
    :param embed_dim: mixing width E (32)
    :param hypernet_dim: hypernetwork width H (64)
    """

    def __init__(self, n_agents: int, state_dim: int, embed_dim: int = 32, hypernet_dim: int = 64) -> None:
        super().__init__()
        self.n_agents, self.embed_dim = n_agents, embed_dim
        self.hyper_w1 = nn.Sequential(
            nn.Linear(state_dim, hypernet_dim), nn.ReLU(), nn.Linear(hypernet_dim, n_agents * embed_dim)
        )
        self.hyper_b1 = nn.Linear(state_dim, embed_dim)
        self.hyper_w2 = nn.Sequential(nn.Linear(state_dim, hypernet_dim), nn.ReLU(), nn.Linear(hypernet_dim, embed_dim))
        self.hyper_v = nn.Sequential(nn.Linear(state_dim, embed_dim), nn.ReLU(), nn.Linear(embed_dim, 1))

    def forward(self, agent_qs: th.Tensor, state: th.Tensor) -> th.Tensor:
        """``agent_qs (..., N)`` and ``state (..., S)`` to ``Q_tot (..., 1)``."""
        lead = agent_qs.shape[:-1]
        qs = agent_qs.reshape(-1, 1, self.n_agents)
        s = state.reshape(-1, state.shape[-1])
        w1 = self.hyper_w1(s).abs().view(-1, self.n_agents, self.embed_dim)
        b1 = self.hyper_b1(s).view(-1, 1, self.embed_dim)
        hidden = F.elu(th.bmm(qs, w1) + b1)
        w2 = self.hyper_w2(s).abs().view(-1, self.embed_dim, 1)
        v = self.hyper_v(s).view(-1, 1, 1)
        return (th.bmm(hidden, w2) + v).reshape(*lead, 1)


class VDNMixer(nn.Module):
    """Value decomposition (Sunehag et al. 2017): Q_tot = sum_n Q_n."""

    def forward(self, agent_qs: th.Tensor, state: th.Tensor) -> th.Tensor:
        return agent_qs.sum(dim=-1, keepdim=True)


class IndependentMixer(nn.Module):
    """No mixing (independent Q-learning on the team reward): every Q_n is its own target."""

    def forward(self, agent_qs: th.Tensor, state: th.Tensor) -> th.Tensor:
        return agent_qs


def make_mixer(mixer: str | None, n_agents: int, state_dim: int, **mixer_kwargs) -> nn.Module:
    """``"qmix"``, ``"vdn"`` or ``None`` (independent learners) to a mixer module."""
    if mixer == "qmix":
        return QMixer(n_agents, state_dim, **mixer_kwargs)
    if mixer_kwargs:
        raise ValueError(f"mixer_kwargs {sorted(mixer_kwargs)} are only used by mixer='qmix', got mixer={mixer!r}")
    if mixer == "vdn":
        return VDNMixer()
    if mixer is None:
        return IndependentMixer()
    raise ValueError(f"mixer must be one of {MIXERS}, got {mixer!r}")
