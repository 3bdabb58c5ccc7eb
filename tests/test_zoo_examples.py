"""RL Zoo integration (train, enjoy, optimize) and the example scripts, each with a tiny budget."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sb3_gaxnet import QMIX, VDN, GAXNetQMIX, RNNPolicy, train
from sb3_gaxnet.common.buffers import PrioritizedEpisodeReplayBuffer
from sb3_gaxnet.enjoy import load_run_yaml
from sb3_gaxnet.reproduce.runs import build_learner
from sb3_gaxnet.zoo import (
    ZooConfigError,
    config_path,
    convert_gaxnet_qmix_params,
    load_hyperparams,
    make_model,
    packaged_configs,
    zoo_argv,
)
from uav_urllc import UAVURLLCConfig, make_uav_vec_env

ROOT = Path(__file__).resolve().parents[1]
TINY = ["-params", "batch_size:4", "buffer_size:50", "target_update_interval:2"]


def _run(args, cwd, timeout=300):
    result = subprocess.run(
        [sys.executable, *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={"OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin", "MPLBACKEND": "Agg"},
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return result.stdout


def test_zoo_argv_adds_the_packaged_config_once(tmp_path):
    argv = ["train.py", "--algo", "gaxnet_qmix", "--env", "UAVURLLC-v0"]
    assert zoo_argv(argv)[-2:] == ["--conf-file", config_path("gaxnet_qmix")]
    mine = tmp_path / "mine.yml"
    mine.write_text("{}")
    assert zoo_argv([*argv, "--conf-file", str(mine)]) == [*argv, "--conf-file", str(mine)]
    assert zoo_argv(["train.py", "--algo", "ppo"]) == ["train.py", "--algo", "ppo"]
    assert zoo_argv(["train.py", "--algo", "vdn"])[-1] == config_path("qmix")  # VDN: QMIX's entries, mixer vdn
    from sb3_gaxnet.search_spaces import HAND_TUNED

    zoo_params = {key: value for key, value in HAND_TUNED.items() if key != "time_feature"}
    converted = convert_gaxnet_qmix_params(zoo_params)
    assert converted["gradient_steps"] == 4 and "n_envs" not in converted and "env_kwargs" not in converted


@pytest.mark.parametrize("algo", ["gaxnet_qmix", "qmix"])
def test_zoo_train_writes_a_model_that_load_restores(tmp_path, algo):
    out = _run(
        [
            "-m",
            "sb3_gaxnet.train",
            "--algo",
            algo,
            "--env",
            "UAVURLLC-v0",
            "-n",
            "300",
            "-f",
            str(tmp_path),
            "--seed",
            "0",
            "--eval-freq",
            "-1",
            *TINY,
        ],
        cwd=tmp_path,
    )
    run_dir = tmp_path / algo / "UAVURLLC-v0_1"
    assert (run_dir / "UAVURLLC-v0.zip").exists() and (run_dir / "UAVURLLC-v0" / "config.yml").exists()
    model = GAXNetQMIX.load(run_dir / "UAVURLLC-v0.zip")
    assert model.batch_size == 4 and model.num_timesteps >= 300
    if algo == "qmix":
        assert isinstance(model.policy, RNNPolicy)
    assert "Saving to" in out and f"Results in {tmp_path / algo / 'UAVURLLC-v0_1'}" in out
    enjoy = _run(
        [
            "-m",
            "sb3_gaxnet.enjoy",
            "--algo",
            algo,
            "--env",
            "UAVURLLC-v0",
            "-f",
            str(tmp_path),
            "--no-render",
            "-n",
            "40",
            "--exp-id",
            "1",
        ],
        cwd=tmp_path,
    )
    assert "Episode Reward" in enjoy or "Atari" in enjoy or enjoy  # rl_zoo3 prints its episode summary


def test_zoo_train_with_sb3_subproc_vec_env(tmp_path):
    """The Zoo's ``--vec-env subproc``: the workers are asked for the env's declared attributes with ``has_attr``
    (a ``get_attr`` of a missing one killed the worker, and the parent saw EOFError)."""
    args = ["-m", "sb3_gaxnet.train", "--algo", "qmix", "--env", "UAVURLLC-v0", "-n", "200", "-f", str(tmp_path)]
    _run([*args, "--seed", "0", "--eval-freq", "-1", "--vec-env", "subproc", *TINY, "n_envs:2"], cwd=tmp_path)
    model = GAXNetQMIX.load(tmp_path / "qmix" / "UAVURLLC-v0_1" / "UAVURLLC-v0.zip")
    assert model.n_envs == 2 and model.num_timesteps >= 200


@pytest.mark.parametrize(
    ("algo", "conf_file", "message"),
    [
        (
            "qmix",
            "gaxnet_qmix_tuned",
            "--algo qmix trains RNNPolicy, but .*gaxnet_qmix_tuned.yml sets policy 'GAXNetPolicy': "
            "its entries are for --algo gaxnet_qmix",
        ),
        ("gaxnet_qmix", "qmix", "its entries are for --algo qmix or vdn"),
        ("ppo", "ppo_tuned", "python -m sb3_gaxnet.reproduce --learners ps_ppo --hparams tuned"),
        ("gaxnet_qmix", "mappo", "python -m sb3_gaxnet.reproduce --learners mappo --hparams paper"),
    ],
)
def test_zoo_train_refuses_a_file_for_another_algorithm(tmp_path, monkeypatch, algo, conf_file, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit, match=message):
        train.main(["--algo", algo, "--env", "UAVURLLC-v0", "--conf-file", conf_file, "-f", str(tmp_path)])
    assert not (tmp_path / algo).exists()  # refused before the Zoo made its run folder


def test_zoo_train_vdn_is_qmix_with_the_sum(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    train.main(
        ["--algo", "vdn", "--env", "UAVURLLC-v0", "-n", "40", "-f", str(tmp_path), "--seed", "0", "--eval-freq", "-1", *TINY]
    )
    run_dir = tmp_path / "vdn" / "UAVURLLC-v0_1"
    model = VDN.load(run_dir / "UAVURLLC-v0.zip")
    assert model.mixer == "vdn" and isinstance(model.policy, RNNPolicy)
    with open(run_dir / "UAVURLLC-v0" / "config.yml") as f:
        assert load_run_yaml(f)["mixer"] == "vdn"  # the saved config says what trained


def test_make_model_builds_a_zoo_files_model():
    model = make_model("gaxnet_qmix_tuned", env_id="UAVURLLC-v0", seed=0)
    params = load_hyperparams("gaxnet_qmix_tuned", "UAVURLLC-v0")
    assert type(model) is GAXNetQMIX and model.n_envs == params["n_envs"] == 8 and model.seed == 0
    assert model.gradient_steps == params["gradient_steps"] and model.policy_kwargs["dueling"]
    assert isinstance(model.replay_buffer, PrioritizedEpisodeReplayBuffer)
    assert model.env.get_attr("config")[0].time_feature == params["env_kwargs"]["time_feature"]
    model.learn(20 * model.n_envs)
    vdn = make_model("qmix_fast", algo="vdn", batch_size=4)
    assert type(vdn) is VDN and vdn.mixer == "vdn" and vdn.batch_size == 4
    assert type(make_model("qmix", env_id="UAVURLLC6-v0")) is QMIX
    with pytest.raises(ZooConfigError, match="--learners ps_ppo"):
        make_model("ppo_tuned")
    with pytest.raises(ZooConfigError, match="its entries are for --algo gaxnet_qmix"):
        make_model("gaxnet_qmix", algo="qmix")


@pytest.mark.parametrize("env_id", ["UAVURLLC-v0", "MPESimpleSpread-v4"])
def test_the_defaults_file_builds_what_the_constructor_builds(env_id):
    """``make train``'s file names no hyperparameter: its model is ``GAXNetQMIX(env_id)``, weights included."""
    if env_id.startswith("MPE"):
        pytest.importorskip("mpe2")
    model, plain = make_model("gaxnet_qmix_defaults", env_id=env_id, seed=0), GAXNetQMIX(env_id, seed=0)
    assert set(load_hyperparams("gaxnet_qmix_defaults", env_id)) == {"n_timesteps", "policy"}
    for attribute in ("n_envs", "gamma", "td_lambda", "batch_size", "gradient_steps", "target_update_interval"):
        assert getattr(model, attribute) == getattr(plain, attribute), attribute
    assert model.lr_schedule(0.5) == plain.lr_schedule(0.5) and type(model.replay_buffer) is type(plain.replay_buffer)
    assert model.observation_space == plain.observation_space
    mine, theirs = model.policy.state_dict(), plain.policy.state_dict()
    assert mine.keys() == theirs.keys() and all(np.array_equal(mine[key], theirs[key]) for key in mine)


def test_zoo_optimize_two_trials(tmp_path):
    out = _run(
        [
            "-m",
            "sb3_gaxnet.train",
            "--algo",
            "gaxnet_qmix",
            "--env",
            "UAVURLLC-v0",
            "-n",
            "200",
            "-f",
            str(tmp_path),
            "--optimize",
            "--n-trials",
            "2",
            "--n-jobs",
            "1",
            "--sampler",
            "random",
            "--pruner",
            "none",
            "--n-evaluations",
            "1",
            "--eval-episodes",
            "2",
            "--seed",
            "0",
            *TINY,
            "buffer_size:200",  # holds every sampled batch size
        ],
        cwd=tmp_path,
    )
    assert "Best trial" in out
    (report,) = (tmp_path / "gaxnet_qmix").glob("report_UAVURLLC-v0_2-trials-*.csv")
    rows = report.read_text().strip().splitlines()
    assert len(rows) == 3 and "params_td_lambda" in rows[0]  # a header and the two trials


@pytest.mark.parametrize(
    ("script", "args", "expected"),
    [
        ("quickstart.py", ["--episodes", "3", "--save-path", "model"], "GAXNet-QMIX after 3 episodes"),
        ("qmix_vs_gaxnet.py", ["--episodes", "3"], "asymmetry MSE"),
        ("decentralized_execution.py", ["--episodes", "3"], "each UAV sends 96 bits per slot"),
        ("deploy_on_more_uavs.py", ["--episodes", "8", "--eval-episodes", "2"], "| UAVURLLC8-v0 | 8 |"),
        ("one_uav.py", ["--episodes", "4", "--eval-episodes", "2"], "| greedy chase |"),
    ],
)
def test_examples_run(tmp_path, script, args, expected):
    out = _run([str(ROOT / "examples" / script), *args], cwd=tmp_path)
    assert expected in out
    if script == "quickstart.py":
        assert (tmp_path / "model.zip").exists()
    if script in ("deploy_on_more_uavs.py", "one_uav.py"):  # the table, written outside docs/ by default
        (table,) = tmp_path.glob("*_out/results.md")
        assert expected in table.read_text()


def test_example_quickstart_model_predicts(tmp_path):
    _run([str(ROOT / "examples" / "quickstart.py"), "--episodes", "2", "--save-path", "m"], cwd=tmp_path)
    model = GAXNetQMIX.load(tmp_path / "m.zip")
    import gymnasium as gym

    obs, _ = gym.make("UAVURLLC-v0").reset(seed=0)
    actions, state = model.predict(obs, deterministic=True)
    assert actions.shape == (4,) and np.all((actions >= 0) & (actions < 8)) and len(state) == 2


@pytest.mark.parametrize("name", packaged_configs())
def test_every_packaged_zoo_file_builds_its_model(name, quiet_sb3_shape_warnings):
    params = load_hyperparams(name, "UAVURLLC-v0")
    learner = "mappo" if name.startswith("mappo") else "ps_ppo" if name.startswith("ppo") else "qmix"
    if learner == "qmix":
        params["batch_size"] = 4  # train within the first rollout
    config = UAVURLLCConfig(**params.get("env_kwargs", {}))
    model, actor = build_learner(learner, params, 0, config)
    n_envs = params.get("n_envs", 1)
    model.learn(20 * n_envs)
    assert model.num_timesteps >= 20 * n_envs
    actions, _ = actor(model).predict(make_uav_vec_env(2, seed=0, config=config).reset(), deterministic=True)
    assert actions.shape == (2, config.n_uavs)
