"""The package's commands run nothing they read: Zoo hyperparameter files, command-line values and run folders are
parsed as data, and what is not data is refused with the key and value named (rl_zoo3 itself evaluates these
strings, imports the classes they name and reads run folders with ``yaml.UnsafeLoader``)."""

import subprocess
import sys

import pytest
import yaml

from sb3_gaxnet import enjoy, train
from sb3_gaxnet.common.buffers import PrioritizedEpisodeReplayBuffer
from sb3_gaxnet.zoo import ZooConfigError, parse_literal, zoo_hyperparams

CODE = "__import__('os').system('touch pwned') or dict(hidden_dim=8)"
ENTRY = """\
UAVURLLC-v0:
  n_timesteps: 200
  policy: 'RNNPolicy'
  batch_size: 4
  buffer_size: 50
"""


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _train(workdir, *args: str) -> str:
    """``python -m sb3_gaxnet.train`` in-process on qmix; the message it stops with."""
    with pytest.raises(SystemExit) as stop:
        train.main(["--algo", "qmix", "--env", "UAVURLLC-v0", "-f", str(workdir / "logs"), "--seed", "0", *args])
    assert not (workdir / "pwned").exists(), "the command ran code it read"
    return str(stop.value)


@pytest.mark.parametrize(
    ("line", "named"),
    [
        (f'policy_kwargs: "{CODE}"', "policy_kwargs"),
        (f'replay_buffer_kwargs: "{CODE}"', "replay_buffer_kwargs"),
        (f'normalize: "{CODE}"', "normalize"),
        (f'monitor_kwargs: "{CODE}"', "monitor_kwargs"),
        ("replay_buffer_class: \"__import__('os').system('touch pwned')\"", "replay_buffer_class"),
        ("env_wrapper: os.system", "env_wrapper"),
        ("callback: [{os.system: {command: touch pwned}}]", "callback"),
    ],
)
def test_train_runs_no_code_from_a_hyperparameter_file(workdir, line, named):
    conf = workdir / "evil.yml"
    conf.write_text(ENTRY + f"  {line}\n")
    message = _train(workdir, "--conf-file", str(conf))
    assert named in message and str(conf) in message


@pytest.mark.parametrize("option", ["-params", "--env-kwargs", "--eval-env-kwargs"])
def test_train_runs_no_code_from_the_command_line(workdir, capsys, option):
    _train(workdir, option, "policy_kwargs:" + CODE)
    assert "must be a literal" in capsys.readouterr().err


def test_train_runs_no_python_configuration(workdir):
    conf = workdir / "evil.py"
    conf.write_text("import os\nos.system('touch pwned')\nhyperparams = {}\n")
    assert "must be a YAML file" in _train(workdir, "--conf-file", str(conf))


def test_train_as_a_command_runs_no_code(workdir):
    conf = workdir / "evil.yml"
    conf.write_text(ENTRY + f'  policy_kwargs: "{CODE}"\n')
    command = [sys.executable, "-m", "sb3_gaxnet.train", "--algo", "qmix", "--env", "UAVURLLC-v0", "--conf-file", str(conf)]
    result = subprocess.run(command, cwd=workdir, capture_output=True, text=True, timeout=120, env={"OMP_NUM_THREADS": "1"})
    assert result.returncode == 1 and not (workdir / "pwned").exists()
    assert f"policy_kwargs {CODE!r} must be a literal" in result.stderr


def test_the_zoo_sees_replay_buffers_and_kwargs_as_data():
    entry = {"replay_buffer_class": "PrioritizedEpisodeReplayBuffer", "replay_buffer_kwargs": "dict(alpha=0.6, beta=0.4)"}
    parsed = zoo_hyperparams(entry, "mine.yml")
    assert parsed == {
        "replay_buffer_class": PrioritizedEpisodeReplayBuffer,
        "replay_buffer_kwargs": {"alpha": 0.6, "beta": 0.4},
    }
    with pytest.raises(ZooConfigError, match=r"mine.yml: replay_buffer_class 'ReplayBuffer' must be one of the package's"):
        zoo_hyperparams({"replay_buffer_class": "ReplayBuffer"}, "mine.yml")
    with pytest.raises(ZooConfigError, match=r"policy='os\.system' names a class to import"):
        zoo_hyperparams({"policy": "os.system"}, "mine.yml")
    assert parse_literal("train_freq", "(1, 'episode')") == (1, "episode")
    assert parse_literal("policy_kwargs", "{'net_arch': dict(pi=[64], vf=[64])}") == {"net_arch": {"pi": [64], "vf": [64]}}


def _run_folder(workdir, config: str = "policy: RNNPolicy\n", args: str = "env_kwargs: null\n"):
    """A run folder as the Zoo lays it out, with the given ``config.yml`` and ``args.yml``; the model is no model."""
    run = workdir / "logs" / "qmix" / "UAVURLLC-v0_1"
    (run / "UAVURLLC-v0").mkdir(parents=True)
    (run / "UAVURLLC-v0.zip").write_bytes(b"not a model")
    (run / "UAVURLLC-v0" / "config.yml").write_text(config)
    (run / "UAVURLLC-v0" / "args.yml").write_text(args)
    return run


def _enjoy(workdir) -> str:
    with pytest.raises(SystemExit) as stop:
        enjoy.main(["--algo", "qmix", "--env", "UAVURLLC-v0", "-f", str(workdir / "logs"), "--no-render", "-n", "1"])
    assert not (workdir / "pwned").exists(), "the command ran code it read"
    return str(stop.value)


@pytest.mark.parametrize("file", ["config", "args"])
def test_enjoy_runs_no_code_from_a_run_folder(workdir, file):
    evil = "!!python/object/apply:os.system ['touch pwned']\n"
    _run_folder(workdir, **{file: evil})
    message = _enjoy(workdir)
    assert f"{file}.yml is not data as the Zoo writes it" in message and "python/object/apply:os.system" in message


def test_enjoy_evaluates_no_normalize_string(workdir):
    _run_folder(workdir, f'normalize: "{CODE}"\n')
    assert "normalize" in _enjoy(workdir)


def test_a_run_folders_yaml_reads_what_the_zoo_writes(tmp_path):
    from collections import OrderedDict

    written = OrderedDict([("policy", "RNNPolicy"), ("train_freq", (1, "episode")), ("env_kwargs", {"n_uavs": 4})])
    path = tmp_path / "config.yml"
    path.write_text(yaml.dump(written))
    with open(path) as f:
        assert enjoy.load_run_yaml(f) == dict(written)
