"""Nothing lost, nothing learnt silently wrong: concurrent and killed saves, non-finite env values, bad actions,
replay buffers of another rule or another number of envs, the target-update clock of a loaded model, and the
SB3 VecEnvs a user reaches for first."""

import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch as th
from coop_env import DistinctChoiceEnv
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnvWrapper

from sb3_gaxnet import QMIX, GAXNetQMIX, PettingZooJointEnv
from sb3_gaxnet.common.buffers import PrioritizedEpisodeReplayBuffer
from sb3_gaxnet.common.save_util import atomic_save
from uav_urllc import make_uav_vec_env

TINY = {"batch_size": 4, "buffer_size": 50}


# ---------------------------------------------------------------- saves
def _save_repeatedly(path: str, marker: bytes, times: int) -> None:
    for _ in range(times):
        atomic_save(path, lambda target: Path(target).write_bytes(marker * 200_000), "bin")


def test_two_processes_saving_one_path_each_replace_it_whole(tmp_path):
    path = str(tmp_path / "model.bin")
    context = multiprocessing.get_context("fork")  # (spawn would import torch again in each)
    workers = [context.Process(target=_save_repeatedly, args=(path, marker, 30)) for marker in (b"a", b"b")]
    for worker in workers:
        worker.start()
    for worker in workers:
        worker.join(60)
    assert [worker.exitcode for worker in workers] == [0, 0]  # no FileNotFoundError from the other's rename
    content = Path(path).read_bytes()
    assert content in (b"a" * 200_000, b"b" * 200_000)
    assert not list(tmp_path.glob(".*partial"))


def test_a_killed_save_leaves_the_previous_file_and_the_next_save_cleans_up(tmp_path):
    path = tmp_path / "model.bin"
    atomic_save(path, lambda target: Path(target).write_bytes(b"previous"), "bin")
    script = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from sb3_gaxnet.common.save_util import atomic_save\n"
        "def slow(target):\n"
        "    Path(target).write_bytes(b'half')\n"
        "    print('writing', flush=True)\n"
        "    time.sleep(60)\n"
        "atomic_save(sys.argv[1], slow, 'bin')\n"
    )
    process = subprocess.Popen([sys.executable, "-c", script, str(path)], stdout=subprocess.PIPE)
    assert process.stdout.readline().strip() == b"writing"
    os.kill(process.pid, signal.SIGKILL)
    process.wait(10)
    assert path.read_bytes() == b"previous"
    assert len(list(tmp_path.glob(".model.bin.*.partial"))) == 1  # what the killed process left
    atomic_save(path, lambda target: Path(target).write_bytes(b"next"), "bin")
    assert path.read_bytes() == b"next" and not list(tmp_path.glob(".*partial"))


# ---------------------------------------------------------------- non-finite values
class Poisoned(VecEnvWrapper):
    """Makes env 1's reward (or an observation entry) non-finite from step ``at`` on."""

    def __init__(self, venv, at: int, where: str = "reward", value: float = np.nan):
        super().__init__(venv)
        self.at, self.where, self.value, self.t = at, where, value, 0

    def reset(self):
        return self.venv.reset()

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.t += 1
        if self.t >= self.at:
            if self.where == "reward":
                rewards[1] = self.value
            else:
                obs[self.where][1, 0] = self.value
        return obs, rewards, dones, infos


@pytest.mark.parametrize(("where", "value"), [("reward", np.nan), ("reward", np.inf), ("own", np.nan)])
def test_a_non_finite_reward_or_observation_is_refused_where_it_enters_the_replay(where, value):
    model = GAXNetQMIX("RNNPolicy", Poisoned(make_uav_vec_env(2, seed=0), at=3, where=where, value=value), **TINY)
    name = "reward" if where == "reward" else "next observation 'own'"  # (both come with step 2 of the episode)
    with pytest.raises(ValueError, match=rf"env 1 gave a non-finite {name} at step 2 of its episode"):
        model.learn(100)
    assert all(th.isfinite(parameter).all() for parameter in model.policy.parameters())


def test_a_nan_observation_of_a_pettingzoo_env_is_named_as_such():
    class NaNObservations(DistinctChoiceEnv):
        def step(self, actions):
            observations, *rest = super().step(actions)
            observations["agent_1"][0] = np.nan
            return observations, *rest

    env = make_vec_env(lambda: PettingZooJointEnv(NaNObservations(), share_observations=True), n_envs=1)
    model = QMIX(env=env, **TINY)
    with pytest.raises(ValueError, match=r"non-finite next observation '(own|others)' at step 0"):
        model.learn(20)


# ---------------------------------------------------------------- actions of a PettingZoo env
@pytest.mark.parametrize("action", [[-1, 0, 1], [0, 3, 1], [99, 0, 0], [1.7, 0, 0], ["1", "0", "0"]])
def test_pettingzoo_joint_env_refuses_actions_outside_its_action_space(action):
    env = PettingZooJointEnv(DistinctChoiceEnv())
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must be integers in \[0, 3\), one per agent"):
        env.step(np.array(action))
    env.step(np.array([2.0, 0.0, 1.0]))  # integral floats are integers


def test_an_agent_that_vanishes_without_being_done_is_named():
    class Vanishing(DistinctChoiceEnv):
        def step(self, actions):
            observations, rewards, terminations, truncations, infos = super().step(actions)
            for table in (observations, rewards, terminations, truncations, infos):
                table.pop("agent_2")
            return observations, rewards, terminations, truncations, infos

    env = PettingZooJointEnv(Vanishing())
    env.reset(seed=0)
    with pytest.raises(NotImplementedError, match=r"agents \['agent_2'\] left the env without being done"):
        env.step(np.array([0, 1, 2]))


# ---------------------------------------------------------------- replay buffers and loading
def test_load_replay_buffer_refuses_another_rule_and_takes_another_number_of_envs(tmp_path):
    uniform = GAXNetQMIX("RNNPolicy", make_uav_vec_env(2, seed=0), seed=0, replay_buffer_class=None, **TINY)
    uniform.learn(200)
    uniform.save_replay_buffer(tmp_path / "uniform")
    prioritized = GAXNetQMIX(
        "RNNPolicy", make_uav_vec_env(2, seed=0), replay_buffer_class=PrioritizedEpisodeReplayBuffer, **TINY
    )
    with pytest.raises(ValueError, match="is a EpisodeReplayBuffer, this model replays with a PrioritizedEpisodeReplayBuffer"):
        prioritized.load_replay_buffer(tmp_path / "uniform.pkl")
    prioritized.learn(100)
    prioritized.save_replay_buffer(tmp_path / "prioritized")
    with pytest.raises(ValueError, match="is a PrioritizedEpisodeReplayBuffer, this model replays with a EpisodeReplayBuffer"):
        uniform.load_replay_buffer(tmp_path / "prioritized.pkl")
    four = GAXNetQMIX("RNNPolicy", make_uav_vec_env(4, seed=1), replay_buffer_class=None, **TINY)
    four.load_replay_buffer(tmp_path / "uniform.pkl")
    stored = four.replay_buffer.n_episodes
    assert four.replay_buffer.n_envs == 4 and stored == uniform.replay_buffer.n_episodes
    four.learn(80)  # one rollout of 4 envs: no broadcast error, 4 more episodes
    assert four.replay_buffer.n_episodes == stored + 4


def test_a_loaded_model_keeps_its_target_update_clock(tmp_path):
    # a constant rate: the default falls to 0 at the end of a run, where the last rollouts would change nothing
    model = QMIX(env=make_uav_vec_env(2, seed=0), target_update_interval=4, learning_rate=1e-3, **TINY)
    model.learn(120)  # 6 episodes: a target update at episode 4, the next due at 8
    model.save(tmp_path / "model")
    loaded = QMIX.load(tmp_path / "model", env=make_uav_vec_env(2, seed=0))
    loaded.replay_buffer = model.replay_buffer  # (the model file holds no replay)
    before = [parameter.clone() for parameter in loaded.q_net_target.parameters()]
    loaded.learn(40, reset_num_timesteps=False)  # episodes 7 and 8: the update due at 8
    assert any(not th.equal(a, b) for a, b in zip(before, loaded.q_net_target.parameters()))


def test_qmix_logs_under_its_own_name(tmp_path):
    model = QMIX(env=make_uav_vec_env(2, seed=0), tensorboard_log=str(tmp_path), **TINY)
    model.learn(40)
    assert [path.name for path in tmp_path.iterdir()] == ["QMIX_1"]


# ---------------------------------------------------------------- SB3's VecEnvs
def test_sb3_subproc_vec_env_trains(tmp_path):
    env = make_vec_env(lambda: PettingZooJointEnv(DistinctChoiceEnv()), n_envs=2, vec_env_cls=SubprocVecEnv)
    try:
        model = QMIX(env=env, **TINY)
        model.set_logger(configure(str(tmp_path), ["csv"]))
        start = time.time()
        model.learn(100)
        assert model.n_updates > 0 and time.time() - start < 120
    finally:
        env.close()


def test_the_throughput_bench_says_what_it_measures_as_it_goes(capsys, monkeypatch):
    """``python -m sb3_gaxnet.throughput`` prints each section as it ends (it was silent for minutes); ``--quick``."""
    from sb3_gaxnet import throughput

    monkeypatch.setattr(throughput, "bench_envs", lambda seconds: {"simulator [agent-steps/s]": seconds})
    throughput.main(["--quick", "--skip-training"])
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("# machine:") and lines[1] == "## environments ..."
    assert lines[2].split() == ["simulator", "[agent-steps/s]", "0.50"]  # --quick: half a second per figure
