"""Per-agent layers against torch's own modules, and the mixers (QMIX monotonicity)."""

import pytest
import torch as th

from sb3_gaxnet.common.layers import AgentGRUCell, AgentLinear, keep_agents_, side_by_side
from sb3_gaxnet.common.mixers import IndependentMixer, QMixer, VDNMixer, make_mixer


def test_agent_linear_applies_each_agents_own_linear():
    th.manual_seed(0)
    layer = AgentLinear(3, 5, 4)
    x = th.randn(3, 7, 2, 5)  # (agents, batch, rest, features)
    y = layer(x)
    for n in range(3):
        reference = x[n] @ layer.weight[n] + layer.bias[n]
        th.testing.assert_close(y[n], reference)
    assert not th.allclose(y[0], x[0] @ layer.weight[1] + layer.bias[1])


def test_shared_agent_linear_uses_one_set_of_weights():
    layer = AgentLinear(3, 5, 4, share=True)
    x = th.randn(2, 3, 5)
    assert layer.weight.shape == (1, 5, 4)
    th.testing.assert_close(layer(x), x @ layer.weight[0] + layer.bias[0])


@pytest.mark.parametrize("share", [False, True])
def test_side_by_side_layers_equal_each_layer_and_its_gradients(share):
    th.manual_seed(0)
    layers = (AgentLinear(3, 5, 4, share), AgentLinear(3, 5, 2, share))
    x = th.randn(3, 7, 2, 5, requires_grad=True)
    outputs = side_by_side(layers, x)
    g = [th.randn_like(y) for y in outputs]
    grads = th.autograd.grad(sum((y * gy).sum() for y, gy in zip(outputs, g)), [x, *layers[0].parameters()])
    references = [layer(x) for layer in layers]
    reference_grads = th.autograd.grad(sum((y * gy).sum() for y, gy in zip(references, g)), [x, *layers[0].parameters()])
    for y, reference in zip(outputs, references):
        th.testing.assert_close(y, reference)
    for grad, reference in zip(grads, reference_grads):
        th.testing.assert_close(grad, reference)


def test_agent_gru_cell_matches_torch_gru_cell():
    th.manual_seed(0)
    cell = AgentGRUCell(2, 6, 4)
    x, h = th.randn(2, 5, 6), th.randn(2, 5, 4)  # (agents, batch, features)
    out = cell(x, h)
    for n in range(2):
        reference = th.nn.GRUCell(6, 4)
        with th.no_grad():
            reference.weight_ih.copy_(cell.input_linear.weight[n].T)
            reference.weight_hh.copy_(cell.hidden_linear.weight[n].T)
            reference.bias_ih.copy_(cell.input_linear.bias[n])
            reference.bias_hh.copy_(cell.hidden_linear.bias[n])
        th.testing.assert_close(out[n], reference(x[n], h[n]))


def test_keep_agents_restricts_to_one_agents_weights():
    th.manual_seed(0)
    cell = AgentGRUCell(3, 4, 4)
    x, h = th.randn(3, 2, 4), th.randn(3, 2, 4)
    full = cell(x, h)
    keep_agents_(cell, [2])
    assert cell.input_linear.weight.shape[0] == 1
    th.testing.assert_close(cell(x[2:3], h[2:3]), full[2:3])


def test_qmix_is_monotone_in_every_agent_q():
    th.manual_seed(0)
    mixer = QMixer(n_agents=4, state_dim=10)
    qs = th.randn(256, 4, requires_grad=True)
    states = th.randn(256, 10)
    q_tot = mixer(qs, states)
    assert q_tot.shape == (256, 1)
    (grad,) = th.autograd.grad(q_tot.sum(), qs)
    assert (grad >= 0).all()
    # and by finite increments of each agent's utility
    for n in range(4):
        bumped = qs.detach().clone()
        bumped[:, n] += th.rand(256) * 5
        assert (mixer(bumped, states) >= mixer(qs.detach(), states) - 1e-6).all()


def test_qmix_depends_on_the_state():
    mixer = QMixer(n_agents=2, state_dim=3)
    qs = th.ones(4, 2)
    assert not th.allclose(mixer(qs, th.zeros(4, 3)), mixer(qs, th.ones(4, 3)))


def test_qmix_keeps_leading_dimensions():
    mixer = QMixer(n_agents=3, state_dim=5)
    assert mixer(th.randn(2, 7, 3), th.randn(2, 7, 5)).shape == (2, 7, 1)


def test_vdn_and_independent_mixers():
    qs = th.tensor([[1.0, 2.0, 3.0]])
    assert VDNMixer()(qs, None).item() == 6.0
    assert th.equal(IndependentMixer()(qs, None), qs)


def test_make_mixer_rejects_bad_names_and_kwargs():
    assert isinstance(make_mixer("qmix", 2, 3, embed_dim=8), QMixer)
    with pytest.raises(ValueError, match="mixer must be one of"):
        make_mixer("qtran", 2, 3)
    with pytest.raises(ValueError, match="only used by mixer='qmix'"):
        make_mixer("vdn", 2, 3, embed_dim=8)
