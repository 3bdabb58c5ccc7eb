"""Per-agent layers: one set of weights per agent, applied to all agents at once over an agent axis.

Tensors are laid out ``(batch, agents, *rest, features)``; agent ``n`` of the input uses weight
group ``n``. With ``share=True`` a single group serves every agent (parameter sharing).
"""

from __future__ import annotations

import math

import torch as th
from torch import nn


class AgentLinear(nn.Module):
    """``y[:, n] = x[:, n] @ W_n + b_n``: a ``Linear`` per agent, batched with ``bmm`` (no loop over agents).

    :param n_agents: number of agents (weight groups unless ``share``)
    :param in_features: input size
    :param out_features: output size
    :param share: one weight group for all agents
    """

    def __init__(self, n_agents: int, in_features: int, out_features: int, share: bool = False) -> None:
        super().__init__()
        groups = 1 if share else n_agents
        self.in_features, self.out_features = in_features, out_features
        self.weight = nn.Parameter(th.empty(groups, in_features, out_features))
        self.bias = nn.Parameter(th.empty(groups, out_features))
        self.reset_parameters()

    def reset_parameters(self, fan_in: int | None = None) -> None:
        # nn.Linear's default: U(-1/sqrt(fan_in), 1/sqrt(fan_in)) for weights and biases
        bound = 1.0 / math.sqrt(fan_in or self.in_features) if (fan_in or self.in_features) > 0 else 0.0
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    @property
    def shared(self) -> bool:
        return self.weight.shape[0] == 1

    def forward(self, x: th.Tensor) -> th.Tensor:
        if self.shared:
            return x @ self.weight[0] + self.bias[0]
        batch, n_agents = x.shape[:2]
        rest = x.shape[2:-1]
        # (B, N, *rest, in) -> (N, B * prod(rest), in), one matmul per agent in a single bmm
        x_agents = x.transpose(0, 1).reshape(n_agents, -1, self.in_features)
        y = th.baddbmm(self.bias[:, None, :], x_agents, self.weight)
        return y.reshape(n_agents, batch, *rest, self.out_features).transpose(0, 1)

    def keep_agents_(self, agent_ids: list[int]) -> None:
        """Keep only the weights of ``agent_ids`` (in place), so the layer runs just those agents."""
        if not self.shared:
            self.weight = nn.Parameter(self.weight.detach()[agent_ids].clone())
            self.bias = nn.Parameter(self.bias.detach()[agent_ids].clone())

    def extra_repr(self) -> str:
        return f"groups={self.weight.shape[0]}, in_features={self.in_features}, out_features={self.out_features}"


class AgentGRUCell(nn.Module):
    """A ``GRUCell`` per agent (same equations and initialisation as ``torch.nn.GRUCell``).

    ``forward(x, h)`` with ``x (B, N, *rest, input_size)`` and ``h (B, N, *rest, hidden_size)``.
    """

    def __init__(self, n_agents: int, input_size: int, hidden_size: int, share: bool = False) -> None:
        super().__init__()
        self.hidden_size = hidden_size
        self.input_linear = AgentLinear(n_agents, input_size, 3 * hidden_size, share)
        self.hidden_linear = AgentLinear(n_agents, hidden_size, 3 * hidden_size, share)
        for layer in (self.input_linear, self.hidden_linear):
            layer.reset_parameters(fan_in=hidden_size)

    def forward(self, x: th.Tensor, h: th.Tensor) -> th.Tensor:
        gi = self.input_linear(x)
        gh = self.hidden_linear(h)
        i_r, i_z, i_n = gi.chunk(3, dim=-1)
        h_r, h_z, h_n = gh.chunk(3, dim=-1)
        reset = th.sigmoid(i_r + h_r)
        update = th.sigmoid(i_z + h_z)
        candidate = th.tanh(i_n + reset * h_n)
        return (1.0 - update) * candidate + update * h


def keep_agents_(module: nn.Module, agent_ids: list[int]) -> None:
    """Restrict every per-agent layer inside ``module`` to the weights of ``agent_ids`` (in place)."""
    for layer in module.modules():
        if isinstance(layer, AgentLinear):
            layer.keep_agents_(agent_ids)
