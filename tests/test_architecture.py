"""The layering the package promises: common/ never imports an algorithm, the algorithm names no task key,
and the task's metrics reach the logs through the callback the env declares."""

import ast
from pathlib import Path

from stable_baselines3 import DQN
from stable_baselines3.common.logger import configure

from sb3_gaxnet.common.callbacks import declared_callbacks
from uav_urllc import URLLCMetricsCallback, make_uav_vec_env
from uav_urllc.callbacks import INFO_KEYS

PACKAGE = Path(__file__).resolve().parents[1] / "sb3_gaxnet"


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_common_imports_no_algorithm_package():
    for path in (PACKAGE / "common").glob("*.py"):
        assert not any(name.startswith("sb3_gaxnet.gaxnet_qmix") for name in _imports(path)), path.name


def test_the_algorithm_names_no_task_info_key():
    source = (PACKAGE / "gaxnet_qmix" / "gaxnet_qmix.py").read_text()
    for key in (*INFO_KEYS, "uav_urllc"):
        assert f'"{key}"' not in source and f"'{key}'" not in source and f"import {key}" not in source, key


def test_envs_declare_their_metrics_callback():
    (callback,) = declared_callbacks(make_uav_vec_env(2))
    assert isinstance(callback, URLLCMetricsCallback)
    assert declared_callbacks(None) == []


def test_the_metrics_callback_serves_any_sb3_algorithm(tmp_path):
    model = DQN("MlpPolicy", "UAVURLLCSingle-v0", learning_starts=10, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(200, callback=URLLCMetricsCallback(), log_interval=1)
    header = (tmp_path / "progress.csv").read_text().splitlines()[0].split(",")
    assert "rollout/ep_in_range_frac" in header and "rollout/ep_collisions_mean" in header
