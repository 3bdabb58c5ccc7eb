"""Nothing silently wrong: provenance of benchmark runs, workers that die with their parent, clear errors."""

import copy
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN

import sb3_gaxnet
from sb3_gaxnet import GAXNetQMIX
from sb3_gaxnet.enjoy import _no_download, enjoy_argv
from sb3_gaxnet.gaxnet_qmix.decentralized import decentralized_agents
from sb3_gaxnet.reproduce import cli, runs
from sb3_gaxnet.reproduce.periodic import PeriodicEvaluation
from sb3_gaxnet.reproduce.runs import RunSpec, check_done
from sb3_gaxnet.zoo import load_hyperparams, parse_policy_kwargs, zoo_argv
from uav_urllc import make_uav_vec_env

ROOT = Path(__file__).resolve().parents[1]
TINY = {"batch_size": 4, "buffer_size": 50}


# ---------------------------------------------------------------- benchmark provenance
def _references(out, *extra):
    return ["--learners", "random", "greedy", "--final-episodes", "4", "--workers", "1", "--out", str(out), *extra]


def test_a_finished_run_counts_only_with_the_same_identity(tmp_path):
    cli.main(_references(tmp_path, "--seeds", "2"))
    spec = RunSpec("random", "paper", 1, 20, 10, 4, 4, str(tmp_path))
    assert check_done(spec)
    stored = json.loads((spec.path / "summary.json").read_text())["identity"]
    assert stored["final_episodes"] == 4 and stored["version"] == sb3_gaxnet.__version__
    with pytest.raises(ValueError, match=r"final_episodes: stored 4, asked 5"):
        check_done(RunSpec("random", "paper", 1, 20, 10, 4, 5, str(tmp_path)))
    trained = RunSpec("qmix", "paper", 0, 20, 10, 4, 4, str(tmp_path), overrides=(("batch_size", 4),))
    assert trained.identity()["hyperparams"]["batch_size"] == 4
    assert trained.identity() != RunSpec("qmix", "paper", 0, 30, 10, 4, 4, str(tmp_path)).identity()
    # the task as resolved, its defaults included: the paper's observation is not the default one
    assert trained.identity()["task_config"]["time_feature"] is False  # the paper Zoo entry's
    defaults = RunSpec("qmix", "paper", 0, 20, 10, 4, 4, str(tmp_path), hparams="defaults")
    assert defaults.identity()["task_config"]["time_feature"] is True  # UAVURLLCConfig's default


def test_a_run_of_the_defaults_is_refused_once_a_default_changes(tmp_path, monkeypatch):
    spec = RunSpec("qmix", "paper", 0, 20, 10, 4, 4, str(tmp_path), hparams="defaults")
    stored = spec.identity()["constructor_defaults"]
    assert stored["sb3_gaxnet.gaxnet_qmix.policies.RNNPolicy"]["share_parameters"] is True  # inherited, resolved
    assert stored["sb3_gaxnet.gaxnet_qmix.gaxnet_qmix.GAXNetQMIX"]["td_lambda"] == 0.5
    ppo = RunSpec("ps_ppo", "paper", 0, 20, 10, 4, 4, str(tmp_path), hparams="defaults").identity()
    assert ppo["constructor_defaults"]["stable_baselines3.ppo.ppo.PPO"]["n_steps"] == 2048
    assert "constructor_defaults" not in RunSpec("qmix", "paper", 0, 20, 10, 4, 4, str(tmp_path)).identity()  # a Zoo file's
    spec.path.mkdir(parents=True)
    (spec.path / "summary.json").write_text(json.dumps({"identity": spec.identity()}))
    assert check_done(spec)
    changed = copy.deepcopy(stored)
    changed["sb3_gaxnet.gaxnet_qmix.policies.RNNPolicy"]["share_parameters"] = False
    monkeypatch.setattr(runs, "constructor_defaults", lambda learner, policy: changed)
    with pytest.raises(
        ValueError,
        match=r"constructor_defaults\.sb3_gaxnet\.gaxnet_qmix\.policies\.RNNPolicy\.share_parameters: stored True, asked "
        r"False\)",
    ):
        check_done(spec)
    before = {key: value for key, value in spec.identity().items() if key != "constructor_defaults"}
    (spec.path / "summary.json").write_text(json.dumps({"identity": before}))  # made before they were part of it
    with pytest.raises(ValueError, match=r"constructor_defaults: stored None, asked 3 entries\)"):
        check_done(spec)


def test_a_journal_copy_of_a_summary_outlives_the_run_folder(tmp_path):
    cli.main(_references(tmp_path / "runs", "--seeds", "1"))
    spec = RunSpec("random", "paper", 0, 20, 10, 4, 4, str(tmp_path / "runs"))
    entry = tmp_path / "journal" / "random_s0.json"
    entry.parent.mkdir()
    shutil.copy(spec.path / "summary.json", entry)
    shutil.rmtree(tmp_path / "runs")
    assert not check_done(spec) and check_done(spec, entry)
    assert not check_done(spec, tmp_path / "journal" / "absent.json")
    with pytest.raises(ValueError, match=r"random_s0.json holds a finished run .*final_episodes: stored 4, asked 5"):
        check_done(RunSpec("random", "paper", 0, 20, 10, 4, 5, str(tmp_path / "runs")), entry)


def test_an_algorithm_that_steps_past_the_budget_is_evaluated_once_there():
    # PPO ends its rollout: 3 rollouts of 16 steps for a budget of 40, so 8 steps past it
    from stable_baselines3 import PPO

    evaluated = []
    callback = PeriodicEvaluation(10, 40, 1, evaluated.append, unit="steps")
    model = PPO("MlpPolicy", "CartPole-v1", n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(40, callback=callback)
    assert model.num_timesteps == 48
    assert evaluated == [10, 20, 30, 40]


def test_the_cli_refuses_stale_runs_and_aggregates_exactly_the_runs_asked(tmp_path, capsys):
    cli.main(_references(tmp_path, "--seeds", "2"))
    with pytest.raises(SystemExit, match="final_episodes: stored 4, asked 6"):
        cli.main([*_references(tmp_path, "--seeds", "2")[:-2], "--out", str(tmp_path), "--final-episodes", "6"])
    capsys.readouterr()
    cli.main(_references(tmp_path, "--seeds", "1"))
    output = capsys.readouterr().out
    assert "2 runs, 2 already done, 0 to do" in output
    assert "| random | 1 |" in (tmp_path / "paper" / "paper" / "results.md").read_text()  # seed 1 is on disk, not asked
    cli.main([*_references(tmp_path, "--seeds", "1"), "--final-episodes", "6", "--force"])
    assert "2 runs, 0 already done, 2 to do" in capsys.readouterr().out
    assert json.loads((tmp_path / "paper/paper/random/seed_0/summary.json").read_text())["identity"]["final_episodes"] == 6


def test_held_out_seeds_and_the_seeds_table(tmp_path):
    cli.main(_references(tmp_path, "--first-seed", "10", "--seeds", "2"))
    root = tmp_path / "paper" / "paper"
    assert sorted(p.name for p in (root / "random").iterdir()) == ["seed_10", "seed_11"]
    rows = (root / "seeds.csv").read_text().splitlines()
    assert rows[0] == "learner,seed,return,collisions" and rows[1].startswith("random,10,") and len(rows) == 5
    assert "--first-seed 10 --seeds 1" in (root / "random" / "seed_10" / "command.txt").read_text()
    with pytest.raises(FileNotFoundError, match="no packaged hyperparameter file 'ppo_fast'"):
        RunSpec("ps_ppo", "paper", 0, 20, 10, 4, 4, str(tmp_path), hparams="fast").hyperparams()


def test_smoke_runs_go_elsewhere_by_default():
    assert cli.parse_args(["--smoke"]).out == cli.SMOKE_OUT != cli.parse_args([]).out == cli.DEFAULT_OUT
    assert cli.parse_args(["--smoke", "--out", "x"]).out == "x"


def test_workers_die_with_their_parent(tmp_path):
    script = tmp_path / "pool.py"
    script.write_text(
        "import os, time\n"
        "from sb3_gaxnet.reproduce.cli import worker_pool\n"
        "if __name__ == '__main__':\n"
        "    pool = worker_pool(1)\n"
        "    print(pool.submit(os.getpid).result(), flush=True)\n"
        "    pool.submit(time.sleep, 120)\n"
        "    time.sleep(120)\n"
    )
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    worker = int(parent.stdout.readline())
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 15
    while time.time() < deadline and _alive(worker):
        time.sleep(0.2)
    assert not _alive(worker), "the worker outlived the killed benchmark process"


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in state  # a zombie has exited


# ---------------------------------------------------------------- clear errors
def test_no_env_gives_a_clear_error():
    with pytest.raises(ValueError, match="needs an env to build its networks"):
        GAXNetQMIX("GAXNetPolicy")


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"gamma": 1.5}, r"gamma must be a finite number in \(0, 1\], got 1.5"),
        ({"gamma": 0.0}, r"gamma must be a finite number in \(0, 1\], got 0.0"),
        ({"exploration_initial_eps": 2}, r"exploration_initial_eps must be a finite number in \[0, 1\], got 2"),
        ({"exploration_final_eps": -0.1}, r"exploration_final_eps must be a finite number in \[0, 1\], got -0.1"),
        ({"exploration_fraction": 1.5}, r"exploration_fraction must be a finite number in \[0, 1\], got 1.5"),
        (
            {"gradient_steps": 0},
            r"gradient_steps must be >= 1, -1 for as many as environment steps, or None for two per episode, got 0",
        ),
        ({"gradient_steps": -2}, r"got -2"),
    ],
)
def test_out_of_range_hyperparameters_are_rejected(kwargs, message):
    with pytest.raises(ValueError, match=message):
        GAXNetQMIX("UAVURLLC-v0", **kwargs)


def test_loading_another_algorithm_names_it(tmp_path):
    DQN("MlpPolicy", "CartPole-v1").save(tmp_path / "dqn")
    with pytest.raises(ValueError, match=r"another algorithm \(its policy is from stable_baselines3.dqn.policies\)"):
        GAXNetQMIX.load(tmp_path / "dqn")


def test_a_replay_buffer_of_other_spaces_is_refused(tmp_path):
    four = GAXNetQMIX("RNNPolicy", make_uav_vec_env(2, seed=0), **TINY)
    four.save_replay_buffer(tmp_path / "buffer")
    six = GAXNetQMIX("RNNPolicy", make_uav_vec_env(2, seed=0, n_uavs=6, init="perimeter"), **TINY)
    with pytest.raises(ValueError, match=r"does not fit this model .* holds episodes of 4 agents .*, not 6 agents"):
        six.load_replay_buffer(tmp_path / "buffer.pkl")
    four.load_replay_buffer(tmp_path / "buffer.pkl")


def test_loading_into_an_env_with_other_n_says_so(tmp_path):
    GAXNetQMIX("RNNPolicy", make_uav_vec_env(2, seed=0), **TINY).save(tmp_path / "rnn")
    with pytest.raises(ValueError, match=r"^the model was trained for 4 agents, the env has 6;") as error:
        GAXNetQMIX.load(tmp_path / "rnn", env=make_uav_vec_env(2, n_uavs=6, init="perimeter"))
    assert len(str(error.value)) < 300  # no space repr


def test_the_pettingzoo_wrapper_is_exported_where_the_error_says():
    from sb3_gaxnet import PettingZooJointEnv

    with pytest.raises(ValueError, match=r"sb3_gaxnet\.PettingZooJointEnv") as error:
        GAXNetQMIX(gym.make("CartPole-v1"))
    assert PettingZooJointEnv.__module__ == "sb3_gaxnet.common.wrappers" and error


# ---------------------------------------------------------------- train on N agents, deploy on another N
N_FREE = {"share_parameters": True, "agent_id": False, "sr_mode": "pairwise"}


def test_a_pairwise_shared_policy_runs_with_another_number_of_agents(tmp_path):
    model = GAXNetQMIX("GAXNetPolicy", make_uav_vec_env(2, seed=0), seed=0, policy_kwargs=N_FREE, **TINY)
    model.learn(200)
    assert model.policy.any_n
    model.save(tmp_path / "four")
    weights = {k: v.clone() for k, v in model.q_net.state_dict().items()}
    for n in (6, 8):
        moved = GAXNetQMIX.load(tmp_path / "four", env=make_uav_vec_env(2, seed=0, n_uavs=n, init="perimeter"))
        assert moved.policy.joint.n_agents == n
        for key, value in moved.q_net.state_dict().items():
            np.testing.assert_array_equal(value.numpy(), weights[key].numpy())
        obs = moved.env.reset()
        actions, state = moved.predict(obs, deterministic=True)
        assert actions.shape == (2, n) and state.sent.shape == (2, n, n - 1)
        agents = decentralized_agents(moved.policy)
        assert len(agents) == n and agents[0].message_size == n - 1
        moved.learn(100)  # training goes on with a fresh mixer for the new state
    for kwargs in ({"sr_mode": "vector", "agent_id": False}, {}):  # the default shares, with an agent id
        assert not GAXNetQMIX("GAXNetPolicy", "UAVURLLC-v0", policy_kwargs=kwargs).policy.any_n
    with pytest.raises(ValueError, match="agent_id=True needs share_parameters=True"):
        GAXNetQMIX("GAXNetPolicy", "UAVURLLC-v0", policy_kwargs={"share_parameters": False, "agent_id": True})


# ---------------------------------------------------------------- Zoo files and commands
def test_a_packaged_config_resolves_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv = ["train.py", "--algo", "gaxnet_qmix", "--conf-file", "zoo_configs/gaxnet_qmix_fast.yml"]
    resolved = zoo_argv(argv)[-1]
    assert Path(resolved).is_file() and Path(resolved).name == "gaxnet_qmix_fast.yml"
    assert zoo_argv(["train.py", "--conf-file=gaxnet_qmix_fast"])[-1] == f"--conf-file={resolved}"
    with pytest.raises(FileNotFoundError, match=r"neither a file nor a packaged .* \['gaxnet_qmix', "):
        zoo_argv(["train.py", "--conf-file", "nowhere.yml"])


def test_policy_kwargs_are_parsed_without_eval():
    assert parse_policy_kwargs("dict(net_arch=dict(pi=[64, 64], vf=[64]))") == {"net_arch": {"pi": [64, 64], "vf": [64]}}
    assert parse_policy_kwargs("{'hidden_dim': 32}") == {"hidden_dim": 32}
    assert load_hyperparams("ppo", "UAVURLLC-v0")["policy_kwargs"]["net_arch"]["pi"] == [64, 64]
    for text in ("__import__('os').system('true')", "dict(activation_fn=nn.ReLU)", "[1, 2]", "dict(**x)"):
        with pytest.raises(ValueError, match="policy_kwargs"):
            parse_policy_kwargs(text)


def test_enjoy_downloads_nothing():
    assert enjoy_argv(["enjoy", "--algo", "qmix"]) == ["enjoy", "--algo", "qmix", "-f", "logs"]
    assert enjoy_argv(["enjoy", "-f", "mine"]) == ["enjoy", "-f", "mine"]
    with pytest.raises(SystemExit, match="downloads nothing at run time"):
        _no_download(algo="qmix", env_name="UAVURLLC-v0", folder="rl-trained-agents", exp_id=0)
    import rl_zoo3.enjoy

    from sb3_gaxnet import enjoy

    argv = sys.argv
    try:
        sys.argv = ["enjoy", "--algo", "qmix", "--env", "UAVURLLC-v0", "-f", "rl-trained-agents", "--no-render"]
        with pytest.raises(SystemExit, match="downloads nothing"):
            enjoy.main()
    finally:
        sys.argv = argv
    assert rl_zoo3.enjoy.download_from_hub is _no_download


def test_make_train_runs_what_the_readme_says():
    makefile = (ROOT / "Makefile").read_text()
    recipe = makefile.split("\ntrain:")[1].split("\n")[1].strip().replace("$(PY)", "python").replace(" $(ARGS)", "")
    assert recipe in (ROOT / "README.md").read_text(), recipe
    assert "--seed 0" in recipe
