"""Per-agent layers: one set of weights per agent, applied to all agents at once over an agent axis.

Tensors are laid out agent-major, ``(agents, *rest, features)``: agent ``n``'s rows are then one
matrix, and a layer is a single ``bmm`` with no transpose. Agent ``n`` of the input uses weight
group ``n``. With ``share=True`` a single group serves every agent (parameter sharing).
"""

from __future__ import annotations

import math

import torch as th
from torch import nn


class AgentLinear(nn.Module):
    """``y[n] = x[n] @ W_n + b_n``: a ``Linear`` per agent, batched with ``bmm`` (no loop over agents).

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
        """``(N, *rest, in) -> (N, *rest, out)``."""
        return agent_linear(x, self.weight, self.bias)

    def keep_agents_(self, agent_ids: list[int]) -> None:
        """Keep only the weights of ``agent_ids`` (in place), so the layer runs just those agents."""
        if not self.shared:
            self.weight = nn.Parameter(self.weight.detach()[agent_ids].clone())
            self.bias = nn.Parameter(self.bias.detach()[agent_ids].clone())

    def extra_repr(self) -> str:
        return f"groups={self.weight.shape[0]}, in_features={self.in_features}, out_features={self.out_features}"


def agent_linear(x: th.Tensor, weight: th.Tensor, bias: th.Tensor) -> th.Tensor:
    """``y[n] = x[n] @ weight[n] + bias[n]`` for ``x (N, *rest, in)``, ``weight (G, in, out)``, ``bias (G, out)``,
    G = N or 1 (shared)."""
    if weight.shape[0] == 1:
        return x @ weight[0] + bias[0]
    n_agents, rest = x.shape[0], x.shape[1:-1]
    x_agents = x.reshape(n_agents, -1, weight.shape[1])  # agent n's rows are one matrix of a single bmm
    y = th.baddbmm(bias[:, None, :], x_agents, weight)
    return y.reshape(n_agents, *rest, weight.shape[2])


def side_by_side(layers: tuple[AgentLinear, ...], x: th.Tensor) -> tuple[th.Tensor, ...]:
    """``tuple(layer(x) for layer in layers)`` as one product: the layers' weights side by side, so that the
    (large) input is read once, forward and backward, and its gradient needs no sum over the layers."""
    weight = th.cat([layer.weight for layer in layers], dim=-1)
    bias = th.cat([layer.bias for layer in layers], dim=-1)
    return agent_linear(x, weight, bias).split([layer.out_features for layer in layers], dim=-1)


class AgentGRUCell(nn.Module):
    """A ``GRUCell`` per agent (same equations and initialisation as ``torch.nn.GRUCell``).

    ``forward(x, h)`` with ``x (N, *rest, input_size)`` and ``h (N, *rest, hidden_size)``.
    """

    def __init__(self, n_agents: int, input_size: int, hidden_size: int, share: bool = False) -> None:
        super().__init__()
        self.hidden_size = hidden_size
        self.input_linear = AgentLinear(n_agents, input_size, 3 * hidden_size, share)
        self.hidden_linear = AgentLinear(n_agents, hidden_size, 3 * hidden_size, share)
        for layer in (self.input_linear, self.hidden_linear):
            layer.reset_parameters(fan_in=hidden_size)

    def forward(self, x: th.Tensor, h: th.Tensor) -> th.Tensor:
        return gru_update(self.input_linear(x), self.hidden_linear(h), h)

    def scan(self, x: th.Tensor, h: th.Tensor) -> th.Tensor:
        """The cell over a sequence: ``x (N, T, *rest, input_size)`` from the state ``h (N, *rest,
        hidden_size)`` before step 0 to every step's state ``(N, T, *rest, hidden_size)``. The input
        map runs once for all steps; only the hidden one is in the loop."""
        states = []
        for input_gates in self.input_linear(x).unbind(1):
            h = gru_update(input_gates, self.hidden_linear(h), h)
            states.append(h)
        return th.stack(states, dim=1)


def gru_update(input_gates: th.Tensor, hidden_gates: th.Tensor, h: th.Tensor) -> th.Tensor:
    """``GRUCell``'s new hidden state from its input gates ``W_i x + b_i`` and hidden gates ``W_h h + b_h``
    (``3 * hidden_size`` each, in torch's r, z, n order). Apart from the layers so that a recurrence can
    compute the input gates of all its steps at once, before its loop."""
    width = 2 * h.shape[-1]
    reset, update = th.sigmoid(input_gates[..., :width] + hidden_gates[..., :width]).chunk(2, dim=-1)
    candidate = th.tanh(input_gates[..., width:] + reset * hidden_gates[..., width:])
    return candidate + update * (h - candidate)


def keep_agents_(module: nn.Module, agent_ids: list[int]) -> None:
    """Restrict every per-agent layer inside ``module`` to the weights of ``agent_ids`` (in place)."""
    for layer in module.modules():
        if isinstance(layer, AgentLinear):
            layer.keep_agents_(agent_ids)
