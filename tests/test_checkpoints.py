"""Training checkpoints that are data: a replay, reward statistics and a whole model go into a file read without
unpickling and come back whole, and a benchmark run stopped part way goes on from its last checkpoint."""

import json
import pickle

import numpy as np
import pytest
import torch as th
from stable_baselines3.common.monitor import load_results

from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.common.buffers import EpisodeReplayBuffer, PrioritizedEpisodeReplayBuffer
from sb3_gaxnet.common.checkpoints import load_checkpoint, restore_checkpoint, save_checkpoint
from sb3_gaxnet.common.reward_transforms import RewardScale
from sb3_gaxnet.reproduce import cli, runs
from sb3_gaxnet.reproduce.runs import CHECKPOINT, run_one
from uav_urllc import make_uav_vec_env

TINY = {"batch_size": 4, "buffer_size": 50, "learning_rate": 1e-3}


def _filled(buffer_class, episodes: int):
    model = GAXNetQMIX(make_uav_vec_env(2, seed=0), seed=0, replay_buffer_class=buffer_class, **TINY)
    model.learn(21 * episodes // 2)
    return model


@pytest.mark.parametrize("buffer_class", [EpisodeReplayBuffer, PrioritizedEpisodeReplayBuffer])
def test_a_replay_comes_back_whole_from_its_arrays(buffer_class):
    model = _filled(buffer_class, 8)
    buffer, fresh = model.replay_buffer, _filled(buffer_class, 0).replay_buffer
    fresh.load_state_arrays(buffer.state_arrays())
    assert (fresh.pos, fresh.full, fresh.n_episodes) == (buffer.pos, buffer.full, buffer.n_episodes) and buffer.pos >= 4
    index = np.arange(buffer.n_episodes)
    for key, value in buffer.batch_at(index).observations.items():
        assert th.equal(fresh.batch_at(index).observations[key], value)
    assert np.array_equal(fresh.writes, buffer.writes) and np.array_equal(fresh.agent_rewards, buffer.agent_rewards)
    if buffer_class is PrioritizedEpisodeReplayBuffer:
        assert np.array_equal(fresh.priorities, buffer.priorities) and fresh.max_priority == buffer.max_priority


def test_a_replay_of_another_buffer_is_refused_with_what_differs():
    prioritised = _filled(PrioritizedEpisodeReplayBuffer, 4).replay_buffer.state_arrays()
    uniform = _filled(EpisodeReplayBuffer, 0).replay_buffer
    with pytest.raises(ValueError, match="priorities"):
        uniform.load_state_arrays({key: value for key, value in prioritised.items() if key != "max_priority"})
    arrays = _filled(EpisodeReplayBuffer, 4).replay_buffer.state_arrays()
    arrays["actions"] = arrays["actions"][:, :3]
    used, agents = arrays["actions"].shape[0], arrays["actions"].shape[2]
    with pytest.raises(ValueError, match=rf"'actions' has shape \({used}, 3, {agents}\), expected \({used}, 20, {agents}\)"):
        uniform.load_state_arrays(arrays)


def test_the_reward_scale_keeps_its_statistics_and_target_coefficient():
    scale, fresh = RewardScale(0.2), RewardScale(0.2)
    scale.observe(np.array([1.0, -2.0, 5.0]))
    scale.on_target_update()
    scale.observe(np.array([3.0]))
    fresh.load_state(scale.state())
    assert (fresh.sigma, fresh.target_factor(), fresh.statistics.count) == (scale.sigma, scale.target_factor(), 4 + 1e-4)
    with pytest.raises(ValueError, match="keeps"):
        fresh.load_state({"mean": 0.0})


def test_a_model_restored_from_its_checkpoint_trains_on_as_its_twin_does(tmp_path):
    """Everything the loss, the replay and the exploration read comes back: two models restored from one checkpoint
    (with their envs seeded alike) end a further stretch of training with the same weights, and those weights differ
    from the checkpoint's."""
    model = _filled(PrioritizedEpisodeReplayBuffer, 12)
    save_checkpoint(tmp_path / "checkpoint.pt", model, {"note": "kept"})
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    twins = []
    for _ in range(2):
        twin = GAXNetQMIX(make_uav_vec_env(2, seed=0), seed=0, **TINY)
        twin.set_random_seed(7)  # the envs of a continued run are seeded afresh
        assert restore_checkpoint(twin, state) == {"note": "kept"}
        assert (twin.num_timesteps, twin.replay_buffer.n_episodes) == (model.num_timesteps, model.replay_buffer.n_episodes)
        assert twin.reward_transforms[-1].sigma == model.reward_transforms[-1].sigma
        twin.learn(42, reset_num_timesteps=False)
        twins.append(th.cat([p.detach().reshape(-1) for p in twin.policy.parameters()]))
    saved = th.cat([p.detach().reshape(-1) for p in model.policy.parameters()])
    assert th.equal(twins[0], twins[1]) and not th.equal(twins[0], saved)


def test_a_checkpoint_is_read_as_data_only(tmp_path):
    """A file that would need unpickling is refused, whatever it holds, and a checkpoint of another model too."""
    path = tmp_path / "checkpoint.pt"

    class Payload:
        def __reduce__(self):
            return (print, ("this ran",))

    path.write_bytes(pickle.dumps({"format": 1, "payload": Payload()}, protocol=2))
    with pytest.raises(ValueError, match="not a checkpoint of data only"):
        load_checkpoint(path)
    th.save({"format": 0}, path)
    with pytest.raises(ValueError, match="not a checkpoint of format 1"):
        load_checkpoint(path)
    save_checkpoint(path, _filled(EpisodeReplayBuffer, 0))
    from sb3_gaxnet import QMIX

    with pytest.raises(ValueError, match="of a GAXNetQMIX, not of a QMIX"):
        restore_checkpoint(QMIX(make_uav_vec_env(1, seed=0), **TINY), load_checkpoint(path))


class _Stop(Exception):
    pass


def _stopped_after_first_checkpoint(spec, monkeypatch):
    """Run ``spec`` with a checkpoint at every evaluation, stopped (as by a kill) right after the first one."""
    save = runs.save_checkpoint

    def save_then_stop(*args, **kwargs):
        save(*args, **kwargs)
        raise _Stop

    with monkeypatch.context() as patch:
        patch.setattr(runs, "save_checkpoint", save_then_stop)
        with pytest.raises(_Stop):
            run_one(spec, checkpoint_every=0.0)


@pytest.mark.parametrize("learner", ["gaxnet", "ps_ppo"])
def test_a_stopped_run_goes_on_from_its_checkpoint(tmp_path, monkeypatch, learner):
    argv = ["--smoke", "--learners", learner, "--seeds", "1", "--episodes", "30", "--out", str(tmp_path)]
    (spec,) = cli.specs_of(cli.parse_args(argv))
    _stopped_after_first_checkpoint(spec, monkeypatch)
    assert (spec.path / CHECKPOINT).exists() and not (spec.path / "summary.json").exists()
    with np.load(spec.path / "evaluations.npz") as data:
        assert data["iterations"].tolist() == [0]  # the evaluation at the start wrote the first checkpoint
    summary = run_one(spec, checkpoint_every=0.0)
    assert summary["resumed_at"] == [0] and summary["identity"] == spec.identity()
    with np.load(spec.path / "evaluations.npz") as data:
        iterations = data["iterations"].tolist()
        assert iterations[0] == 0 and iterations[-1] >= 30 and len(iterations) == 4 and data["returns"].shape == (4, 4)
        assert np.all(np.diff(data["seconds"]) > 0)
    assert not (spec.path / CHECKPOINT).exists()  # a finished run keeps no training checkpoint
    assert (spec.path / "resumed_0.monitor.csv").exists() and len(load_results(str(spec.path))) >= 30


@pytest.mark.parametrize("learner", ["vdn", "ps_ppo"])
def test_a_run_goes_on_from_a_later_checkpoint_and_restart_starts_afresh(tmp_path, monkeypatch, learner):
    """Counted in joint env steps whatever the learner (SB3's PPO counts one step per agent on its VecEnv)."""
    argv = ["--smoke", "--learners", learner, "--seeds", "1", "--episodes", "30", "--out", str(tmp_path)]
    (spec,) = cli.specs_of(cli.parse_args(argv))
    save, calls = runs.save_checkpoint, []

    def save_twice_then_stop(*args, **kwargs):
        save(*args, **kwargs)
        calls.append(args)
        if len(calls) == 2:
            raise _Stop

    monkeypatch.setattr(runs, "save_checkpoint", save_twice_then_stop)
    with pytest.raises(_Stop):
        run_one(spec, checkpoint_every=0.0)
    monkeypatch.undo()
    saved = load_checkpoint(spec.path / CHECKPOINT)["extra"]
    records = saved["records"]
    if learner == "vdn":
        assert records["iterations"] == [0, 10]  # (PPO evaluates when its rollout ends, past 10 episodes)
    episodes, steps = records["iterations"][-1], records["timesteps"][-1]
    assert len(records["iterations"]) == 2 and episodes >= 10 and saved["episodes"] == episodes
    assert steps == 20 * episodes  # the UAV task's episodes are 20 joint steps
    assert run_one(spec, checkpoint_every=0.0)["resumed_at"] == [steps]
    assert [path.name for path in spec.path.glob("resumed_*.monitor.csv")] == [f"resumed_{steps}.monitor.csv"]

    _stopped_after_first_checkpoint(spec, monkeypatch)
    cli.main([*argv, "--restart", "--workers", "1"])
    summary = json.loads((spec.path / "summary.json").read_text())
    assert "resumed_at" not in summary and not list(spec.path.glob("resumed_*.monitor.csv"))


def test_a_checkpoint_of_other_settings_is_not_gone_on_from(tmp_path, monkeypatch, capsys):
    argv = ["--smoke", "--learners", "vdn", "--seeds", "1", "--episodes", "30", "--out", str(tmp_path)]
    (spec,) = cli.specs_of(cli.parse_args(argv))
    _stopped_after_first_checkpoint(spec, monkeypatch)
    (longer,) = cli.specs_of(cli.parse_args([*argv[:-4], "--episodes", "40", "--out", str(tmp_path)]))
    summary = run_one(longer)
    assert "other settings; starting afresh" in capsys.readouterr().out and "resumed_at" not in summary
