"""The PettingZoo-to-joint wrapper, and decentralised execution of trained agents."""

import gymnasium as gym
import numpy as np
import pytest
from coop_env import DistinctChoiceEnv
from gymnasium.utils.env_checker import check_env

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.common.wrappers import PettingZooJointEnv
from sb3_gaxnet.gaxnet_qmix.decentralized import decentralized_agents, exchange_messages, local_observation
from uav_urllc import UAVURLLCVecEnv, make_uav_vec_env, uav_urllc_v0


def test_wrapper_on_the_uav_pettingzoo_face():
    env = PettingZooJointEnv(uav_urllc_v0.parallel_env(), share_observations=True, reward="mean")
    check_env(env, skip_render_check=True)
    assert env.max_episode_steps == 20
    obs, info = env.reset(seed=3)
    reference = uav_urllc_v0.parallel_env()
    ref_obs, ref_infos = reference.reset(seed=3)
    assert info == {**ref_infos["uav_0"], "agents": ref_infos}
    for i, agent in enumerate(reference.possible_agents):
        np.testing.assert_array_equal(obs["own"][i], ref_obs[agent])
    np.testing.assert_array_equal(obs["others"][0, 1], ref_obs["uav_2"])  # agent 0's 2nd other agent
    np.testing.assert_array_equal(obs["state"], reference.state())
    action = np.array([4, 5, 6, 7])
    _, reward, terminated, truncated, info = env.step(action)
    _, ref_rewards, _, _, ref_infos = reference.step({agent: int(a) for agent, a in zip(reference.possible_agents, action)})
    assert reward == ref_rewards["uav_0"] and not terminated and not truncated
    shares = info.pop("agent_rewards")  # the mean of equal team rewards: a quarter each
    np.testing.assert_allclose(shares, [reward / 4] * 4, rtol=1e-6)
    assert info == {**ref_infos["uav_0"], "agents": ref_infos}  # every agent's info, the first agent's at top level


@pytest.mark.parametrize("wrapper_kwargs", [{}, {"share_observations": True}])
def test_gaxnet_qmix_trains_on_the_wrapped_uav_env(wrapper_kwargs):
    model = GAXNetQMIX(PettingZooJointEnv(uav_urllc_v0.parallel_env(), **wrapper_kwargs), batch_size=4, buffer_size=20, seed=0)
    model.learn(200)
    assert model.n_updates > 0
    # the shared observations are stored once, as "own" (the UAV face has a state of its own)
    views = ("others",) if wrapper_kwargs else ()
    assert model.replay_buffer.own_views == views
    assert "others" not in model.replay_buffer.observations or not wrapper_kwargs


def test_wrapper_with_action_masks_and_state():
    env = PettingZooJointEnv(DistinctChoiceEnv(with_action_mask=True))
    check_env(env, skip_render_check=True)
    obs, _ = env.reset()
    assert obs["action_mask"].shape == (3, 3) and obs["action_mask"][0, 2] == 0
    assert obs["state"].shape == (1,)
    model = GAXNetQMIX("RNNPolicy", env, batch_size=4, buffer_size=50, seed=0, exploration_initial_eps=1.0)
    model.learn(300)
    # masked actions are never taken, neither exploring nor greedy
    assert not np.any(model.replay_buffer.actions[: model.replay_buffer.n_episodes, :, 0] == 2)
    obs, _ = env.reset()
    actions, _ = model.predict(obs, deterministic=True)
    assert actions[0] != 2


def test_wrapper_rejects_heterogeneous_agents():
    class Uneven(DistinctChoiceEnv):
        def action_space(self, agent):
            return gym.spaces.Discrete(5 if agent == "agent_0" else 3)

    with pytest.raises(ValueError, match="same Discrete action space"):
        PettingZooJointEnv(Uneven())


@pytest.mark.parametrize("policy", ["GAXNetPolicy", "RNNPolicy"])
def test_learns_the_small_cooperative_env(policy):
    """Three agents must learn different actions: the best return is 5, two agents alike give 3.33.

    VDN solves it on every seed tried (0, 1, 2); QMIX and independent learners often settle on two
    agents alike within this budget (a known weakness of monotonic mixing on such games). The budget is 5 000
    steps: at 3 000 GAXNet's seed 0 passed on the earlier machines and ended at 3.33 on an AMD EPYC (2026-12-25;
    5.0 at 4 000 there; seeds 0 to 2 at 4.67, 4.67 and 5.0 at 5 000), too close to the edge. Per-agent weights: with
    the default shared weights only the agent id tells the agents apart, and they need about 9 000 steps here
    (2.7 to 4.0 at 3 000 on seeds 0 to 2; 4.7 to 5.0 at 9 000 on seeds 0 and 1).
    """
    env = PettingZooJointEnv(DistinctChoiceEnv(), share_observations=True, reward="mean")  # the layout it was tuned on
    model = GAXNetQMIX(
        policy,
        env,
        mixer="vdn",
        batch_size=16,
        buffer_size=500,
        seed=0,
        learning_rate=1e-3,
        target_update_interval=10,
        exploration_initial_eps=1.0,
        exploration_fraction=0.5,
        policy_kwargs={"share_parameters": False},
    )
    model.learn(5000)
    obs, _ = env.reset()
    total, state, start = 0.0, None, np.ones(1, bool)
    for _ in range(5):
        actions, state = model.predict(obs, state, start, deterministic=True)
        start[:] = False
        obs, reward, _, _, _ = env.step(actions)
        total += reward
    assert total >= 4.6


def test_exchange_messages_routes_to_the_addressee():
    messages = np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]])  # messages[m, k]: m to its k-th other
    inbox = exchange_messages(messages)
    assert inbox[0].tolist() == [4, 7, 10]  # from agents 1, 2, 3, each their message to agent 0
    assert inbox[2].tolist() == [2, 5, 12]  # agent 3's others are (0, 1, 2): its 3rd message goes to 2


@pytest.mark.parametrize("policy", ["GAXNetPolicy", "AttentionPolicy", "RNNPolicy"])
@pytest.mark.parametrize("policy_kwargs", [{}, {"share_parameters": True}])
def test_decentralized_execution_equals_the_joint_forward(policy, policy_kwargs):
    model = GAXNetQMIX(
        policy, make_uav_vec_env(2, seed=0, init="random"), batch_size=4, buffer_size=20, seed=0, policy_kwargs=policy_kwargs
    )
    model.learn(200)
    agents = decentralized_agents(model.policy)
    assert agents[0].network.f_out.weight.shape[0] == 1 if hasattr(agents[0].network, "f_out") else True
    expected_bits = 32 * 3 if policy == "GAXNetPolicy" else 0
    assert all(agent.message_bits == expected_bits for agent in agents)
    venv = UAVURLLCVecEnv(1, init="random")
    venv.seed(5)
    obs = venv.reset()
    state, inbox = None, None
    for _ in range(20):
        joint_actions, state = model.predict(obs, state, deterministic=True)
        local = [
            agent.act(local_observation({k: v[0] for k, v in obs.items()}, n), None if inbox is None else inbox[n])
            for n, agent in enumerate(agents)
        ]
        np.testing.assert_array_equal([action for action, _ in local], joint_actions[0])
        if expected_bits:
            sent = np.stack([message for _, message in local])
            np.testing.assert_allclose(sent, state.sent[0], atol=1e-6)  # what the joint state carries as wbar
            inbox = exchange_messages(sent)
        obs, _, _, _ = venv.step(joint_actions)
    assert sum(obs["observable"].ravel()) > 0  # the episode had interacting agents


def test_decentralized_agent_holds_only_its_weights():
    model = GAXNetQMIX("UAVURLLC-v0", batch_size=4, buffer_size=20, policy_kwargs={"share_parameters": False})
    agents = decentralized_agents(model.policy)
    np.testing.assert_array_equal(
        agents[2].network.f_own.weight.detach().numpy()[0], model.q_net.f_own.weight.detach().numpy()[2]
    )
    assert agents[2].network.f_own.weight.shape[0] == 1 and model.q_net.f_own.weight.shape[0] == 4
    shared = GAXNetQMIX("UAVURLLC-v0", batch_size=4, buffer_size=20)  # the default: one set for all, and its id
    agent = decentralized_agents(shared.policy)[2]
    np.testing.assert_array_equal(agent.network.f_own.weight.detach().numpy(), shared.q_net.f_own.weight.detach().numpy())
    assert agent.network.agent_ids.tolist() == [2]
    with pytest.raises(ValueError, match=r"agent_id must be in 0\.\.3"):
        decentralized_agents(model.policy)[0].__class__(model.policy, 4)
