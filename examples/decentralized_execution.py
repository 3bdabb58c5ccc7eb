"""Decentralised execution: each UAV runs its own network and talks to the others only through
the semantic representations it sends (N-1 numbers per slot).

    python examples/decentralized_execution.py --episodes 200
"""

import argparse

import numpy as np

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.gaxnet_qmix.decentralized import decentralized_agents, exchange_messages, local_observation
from uav_urllc import UAVURLLCEnv

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--episodes", type=int, default=200, help="training episodes before running decentralised")
args = parser.parse_args()

model = GAXNetQMIX("UAVURLLC-v0", seed=0)
model.learn(args.episodes * 20)

agents = decentralized_agents(model.policy)  # each holds only its own weights
env = UAVURLLCEnv()
obs, _ = env.reset(seed=7)
inbox, total, done = None, 0.0, False
while not done:
    actions, outgoing = [], []
    for n, agent in enumerate(agents):  # every UAV decides on its own observation and its inbox
        action, message = agent.act(local_observation(obs, n), None if inbox is None else inbox[n])
        actions.append(action)
        outgoing.append(message)
    inbox = exchange_messages(np.stack(outgoing))  # the semantic channel: m's message to n lands in n's inbox
    obs, reward, terminated, truncated, info = env.step(np.array(actions))
    total, done = total + reward, terminated or truncated

bits = agents[0].message_bits
payload = env.config.payload_bits
print(f"team return {total:.2f}; each UAV sends {bits} bits per slot ({bits / payload:.0%} of the {payload}-bit payload)")
