"""The Gymnasium environments: the API (check_env), seeding, spaces, reward and ending, the residual wrapper."""

from __future__ import annotations

import threading
import warnings

import gymnasium
import numpy as np
import pybullet
import pytest
from gymnasium.utils.env_checker import check_env

import scenarios
import scenarios.envs  # registers the ids
import trainers
from cogskills.execution import Executor, ExecutorConfig
from cogskills.memory import SkillMemory
from cogskills.validation import ValidationError
from scenarios.envs import ENV_IDS, PickEnv, ResidualSkill, ValveTurningEnv
from scenarios.estimator import CurrentEstimator, begin_valve_attempt
from scenarios.expert import record_valve

#: positions, velocities, poses and forces have no bound the robot could promise
UNBOUNDED = r".*A Box observation space m(in|ax)imum value is"


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_check_env_passes_without_other_warnings(env_id):
    env = gymnasium.make(env_id)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            warnings.filterwarnings("ignore", message=UNBOUNDED)
            check_env(env.unwrapped)
    finally:
        env.close()


@pytest.mark.parametrize("env_id", ["cogskills/ValveTurning-v0", "cogskills/Pick-v0"])
def test_flattened_observation_lies_in_its_box(env_id):
    env = gymnasium.wrappers.FlattenObservation(gymnasium.make(env_id))
    try:
        obs, _ = env.reset(seed=4)
        assert obs.ndim == 1 and obs in env.observation_space
        obs, *_ = env.step(env.action_space.sample())
        assert obs in env.observation_space
    finally:
        env.close()


def test_module_form_of_the_id_registers_on_make():
    env = gymnasium.make("scenarios.envs:cogskills/Push-v0")
    try:
        assert isinstance(env.unwrapped, PickEnv) and env.unwrapped.action == "push"
        assert env.unwrapped.scenario.grasp == "front"
    finally:
        env.close()


def test_make_keywords_reach_the_world_and_bad_ones_are_refused():
    env = gymnasium.make("cogskills/Pick-v0", object="stone", grasp="lateral")
    try:
        env.reset(seed=1)
        world = env.unwrapped.scenario
        assert (world.object, world.grasp, world.action) == ("stone", "lateral", "pick-up")
    finally:
        env.close()
    with pytest.raises(ValidationError, match="valve"):
        gymnasium.make("cogskills/ValveTurning-v0", valve=7)
    with pytest.raises(ValidationError, match="dt"):
        gymnasium.make("cogskills/Pick-v0", dt=0.0)
    with pytest.raises(ValidationError, match="config.dt"):
        gymnasium.make("cogskills/ValveTurning-v0", config=ExecutorConfig(dt=0.05))


def _array(obs):
    return np.concatenate([np.ravel(obs[k]).astype(float) for k in sorted(obs)])


def test_a_seeded_reset_is_the_world_of_that_seed():
    """reset(seed=s) is scenarios.load(name, seed=s) after the campaigns' reset protocol, bit for bit."""
    env = ValveTurningEnv()
    try:
        obs, info = env.reset(seed=5)
        assert info["world_seed"] == 5 and env.scenario.seed == 5
        world = scenarios.load("valve_turning", seed=5)
        try:
            begin_valve_attempt(world, 5, CurrentEstimator())
            direct = world.sense()
        finally:
            world.close()
        assert np.array_equal(obs["vehicle_pose"], direct.vehicle_pose.astype(np.float32))
        assert np.array_equal(obs["current"], direct.current.astype(np.float32))
        assert obs["current_known"] == 1
    finally:
        env.close()
    pick = PickEnv()
    try:
        obs, _ = pick.reset(seed=6)
        world = scenarios.load("pick", seed=6)
        try:
            direct = world.reset(6)
        finally:
            world.close()
        assert np.array_equal(obs["ee_pose"], direct.ee_pose.astype(np.float32))
        assert np.array_equal(obs["laser"], direct.laser.astype(np.float32))
    finally:
        pick.close()


def test_seeds_change_the_episode_and_unseeded_resets_follow_the_generator():
    env = PickEnv()
    try:
        a, _ = env.reset(seed=1)
        b, _ = env.reset(seed=2)
        assert not np.array_equal(_array(a), _array(b))  # another layout, other sensor noise
        env.reset(seed=3)
        _, first = env.reset()
        _, second = env.reset()
        env.reset(seed=3)
        _, again = env.reset()
        assert first["world_seed"] == again["world_seed"] != second["world_seed"]
    finally:
        env.close()


def test_the_observation_is_what_the_robot_senses_not_the_truth():
    env = ValveTurningEnv()
    try:
        obs, _ = env.reset(seed=2)
        sensed = env.last_observation
        truth = env.scenario.robot.true_pose()
        assert np.array_equal(obs["vehicle_pose"], sensed.vehicle_pose.astype(np.float32))
        assert not np.allclose(obs["vehicle_pose"], truth, atol=1e-4)  # the navigation filter's estimate
        assert obs["target_seen"] == 1
        true_target, _ = env.scenario.robot.target_pose_true()
        assert not np.allclose(obs["target_pose"][:3], true_target, atol=1e-4)  # the detector's, with its error
        assert np.isclose(obs["distance"][0], sensed.distance, rtol=1e-6)
    finally:
        env.close()


def test_unknown_quantities_read_zero_with_their_flag_down():
    env = ValveTurningEnv(estimate_current=False)
    try:
        obs, _ = env.reset(seed=0)
        assert obs["current_known"] == 0 and not obs["current"].any()
        assert env.last_observation.current is None
    finally:
        env.close()


def test_actions_are_the_executors_set_points_scaled_by_its_limits():
    env = ValveTurningEnv()
    try:
        env.reset(seed=0)
        c = env.config
        env.step(np.ones(8, np.float32))
        assert np.allclose(env.scenario.robot.vehicle_setpoint, c.vehicle_speed_limit)
        ee = np.array([0.1, -0.05, 0.0, 0.4])
        action = env.command_to_action(np.zeros(4), ee)
        env.step(action)
        assert np.allclose(env.scenario.robot._ee_command, ee, atol=1e-6)
        with pytest.raises(ValidationError, match="shape"):
            env.step(np.zeros(5, np.float32))
    finally:
        env.close()
    pick = PickEnv()
    try:
        pick.reset(seed=0)
        assert pick.action_space.shape == (5,)
        pick.step(pick.command_to_action(ee=np.zeros(4), gripper=True))
        for _ in range(10):
            pick.step(pick.command_to_action(ee=np.zeros(4), gripper=True))
        assert pick.scenario.robot.arm.jaw_closed
    finally:
        pick.close()


def test_the_world_time_limit_truncates_and_a_collision_terminates():
    env = ValveTurningEnv(time_limit=1.0)
    try:
        env.reset(seed=0)
        steps = 0
        for _ in range(20):
            obs, reward, terminated, truncated, info = env.step(np.zeros(8, np.float32))
            steps += 1
            if terminated or truncated:
                break
        assert (steps, truncated, terminated, reward) == (10, True, False, 0.0)
        assert obs["time"][0] == pytest.approx(1.0)
        env.reset(seed=0)
        env.scenario.collision = True  # the world's rule: a hull-panel contact fails the attempt
        _, reward, terminated, truncated, info = env.step(np.zeros(8, np.float32))
        assert terminated and not truncated and reward == 0.0 and info["collision"]
    finally:
        env.close()


def test_close_releases_the_pybullet_client_and_may_be_repeated():
    env = gymnasium.make("cogskills/ValveTurning-v0")
    env.reset(seed=0)
    cid = env.unwrapped.scenario.pb.id
    assert pybullet.getConnectionInfo(cid)["isConnected"] == 1
    env.close()
    assert pybullet.getConnectionInfo(cid)["isConnected"] == 0
    assert env.unwrapped.scenario is None
    env.close()


# ----------------------------------------------------------------------------- the residual wrapper
@pytest.fixture(scope="module")
def valve_memory(tmp_path_factory):
    """Two scripted valve demonstrations in calm water, trained: the smallest memory the valve skill runs on."""
    url = f"sqlite:///{tmp_path_factory.mktemp('gym') / 'skills.db'}"
    with SkillMemory(url) as memory:
        memory.register(record_valve(2, current="none", seed=0))
        trainers.train(memory, n_gaussians=8)
    memory = SkillMemory(url)
    yield memory
    memory.close()


def _executor_threads():
    return [t for t in threading.enumerate() if t.name == "cogskills-executor"]


def test_the_learned_skill_turns_the_valve_as_the_base_policy(valve_memory):
    env = ResidualSkill(gymnasium.make("cogskills/ValveTurning-v0"), valve_memory)
    try:
        env.reset(seed=3)
        moved = False
        total = 0.0
        for _ in range(900):
            _, reward, terminated, truncated, info = env.step(np.zeros(8, np.float32))
            total += reward
            moved |= bool(np.any(info["base_action"] != 0))
            assert np.array_equal(info["action_sent"], info["base_action"])  # a zero residual changes nothing
            if terminated or truncated:
                break
        assert moved and terminated and not truncated
        assert info["success"] and total == 1.0
        assert not _executor_threads()  # the episode's end stopped the executor
    finally:
        env.close()


def test_the_residual_is_added_to_the_base_action(valve_memory):
    env = ResidualSkill(gymnasium.make("cogskills/ValveTurning-v0"), valve_memory, scale=0.5)
    try:
        env.reset(seed=3)
        residual = np.full(8, 0.4, np.float32)
        for _ in range(30):
            base = env.base_action.copy()
            _, _, terminated, truncated, info = env.step(residual)
            assert np.allclose(info["action_sent"], np.clip(base + 0.5 * residual, -1, 1))
        assert _executor_threads()  # mid-episode: the executor waits for the next step
    finally:
        env.close()
    assert not _executor_threads()  # close() stopped it


def test_a_memory_without_the_skill_aborts_the_run_and_the_robot_holds(tmp_path):
    with SkillMemory(f"sqlite:///{tmp_path / 'empty.db'}") as empty:
        env = ResidualSkill(ValveTurningEnv(), empty)
        try:
            env.reset(seed=0)
            for _ in range(3):
                _, _, terminated, truncated, info = env.step(np.zeros(8, np.float32))
            assert env.result is not None and env.result.reason.startswith("no skill")
            assert not env.base_action.any() and not (terminated or truncated)
            assert not _executor_threads()
        finally:
            env.close()


def test_an_executor_error_reaches_the_caller(monkeypatch, tmp_path):
    def broken(self, max_time=None):
        raise RuntimeError("the executor broke")

    monkeypatch.setattr(Executor, "run", broken)
    with SkillMemory(f"sqlite:///{tmp_path / 'empty.db'}") as empty:
        env = ResidualSkill(ValveTurningEnv(), empty)
        try:
            with pytest.raises(RuntimeError, match="the executor broke"):
                env.reset(seed=0)
            assert not _executor_threads()
        finally:
            env.close()


def test_residual_skill_wraps_only_cogskills_environments():
    other = gymnasium.make("CartPole-v1")
    with pytest.raises(ValidationError, match="cogskills environment"):
        ResidualSkill(other, memory=None)
    other.close()
