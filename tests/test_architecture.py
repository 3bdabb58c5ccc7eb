"""The layering the package promises: common/ never imports an algorithm, the algorithm names no task key,
and the task's metrics reach the logs through the callback the env declares."""

import ast
from pathlib import Path

import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.logger import configure

from sb3_gaxnet import QMIX, Population
from sb3_gaxnet.common.callbacks import declared_callbacks
from sb3_gaxnet.common.reward_transforms import RewardTransform
from sb3_gaxnet.gaxnet_qmix.targets import training_rewards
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


ROOT = PACKAGE.parent


def test_common_imports_no_task_package():
    for path in (PACKAGE / "common").glob("*.py"):
        assert not any(name.split(".")[0] == "uav_urllc" for name in _imports(path)), path.name


def _private_members() -> set[str]:
    """The ``_name`` members of GAXNetQMIX (SB3's included), of a built model, and of the episode buffers."""
    from sb3_gaxnet import GAXNetQMIX
    from sb3_gaxnet.common.buffers import PrioritizedEpisodeReplayBuffer

    model = GAXNetQMIX("RNNPolicy", make_uav_vec_env(1), replay_buffer_class=PrioritizedEpisodeReplayBuffer)
    names = {*dir(GAXNetQMIX), *vars(model), *dir(PrioritizedEpisodeReplayBuffer), *vars(model.replay_buffer)}
    return {name for name in names if name.startswith("_") and not name.startswith("__")}


def test_no_file_outside_the_algorithm_uses_its_private_members():
    private = _private_members()
    assert {"_setup_learn", "_n_updates", "_store", "_maybe_update_target"} <= private
    files = [*PACKAGE.rglob("*.py"), *(ROOT / "scripts").rglob("*.py"), *(ROOT / "tests").rglob("*.py")]
    found = []
    for path in files:
        if (PACKAGE / "gaxnet_qmix") in path.parents or (path.parent == PACKAGE / "common" and path.stem == "buffers"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr in private:
                owner = node.value
                if not (isinstance(owner, ast.Name) and owner.id in ("self", "cls")) and not (
                    isinstance(owner, ast.Call) and isinstance(owner.func, ast.Name) and owner.func.id == "super"
                ):
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} .{node.attr}")
    assert not found, found


def test_module_sizes():
    sizes = {path.relative_to(PACKAGE).as_posix(): len(path.read_text().splitlines()) for path in PACKAGE.rglob("*.py")}
    assert sizes["gaxnet_qmix/gaxnet_qmix.py"] <= 500
    assert not {name: size for name, size in sizes.items() if size > 450}


class StepBonus(RewardTransform):
    """The architecture page's recipe for a learning-rule option, followed once: r + b every step."""

    name = "step_bonus"
    declared = "step_bonus"
    fields = ()

    def apply(self, rewards, batch, coef, gamma, per_agent):
        return rewards + coef * self.term


def test_a_toy_learning_rule_option_is_one_part():
    small = {"batch_size": 4, "buffer_size": 50, "gradient_steps": 2, "target_update_interval": 4}
    model = QMIX(env=make_uav_vec_env(2, seed=0), seed=0, reward_transforms=[StepBonus(0.5, term=1.0)], **small)
    model.learn(200)
    batch = model.replay_buffer.sample(4)
    rewards = training_rewards(batch, model.learning_rule.transforms, model.loss_coefficients())
    th.testing.assert_close(rewards, batch.rewards + 0.5)
    assert model.loss_coefficients()["step_bonus"] == 0.5
    # a population whose replicas differ in its coefficient: each replica is its run alone
    sweep = [{"reward_transforms": [StepBonus(coef, term=1.0)]} for coef in (0.0, 2.0)]
    population = Population(QMIX, lambda seed: make_uav_vec_env(2, seed=seed), seeds=[3, 7], replica_kwargs=sweep, **small)
    population.learn(200)
    for replica, seed, kwargs in zip(population.models, [3, 7], sweep):
        solo = QMIX(env=make_uav_vec_env(2, seed=seed), seed=seed, **kwargs, **small)
        solo.learn(200)
        assert solo.n_updates > 0
        for mine, theirs in zip(replica.policy.state_dict().values(), solo.policy.state_dict().values()):
            th.testing.assert_close(mine, theirs, rtol=1e-5, atol=1e-5)
    first, second = (model.policy.state_dict() for model in population.models)
    assert any(not th.allclose(a, b) for a, b in zip(first.values(), second.values()))
