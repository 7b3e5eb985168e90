"""Tests of the MuJoCo CPU backend: state round trip, per-env models, determinism, blow-ups."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import numpy as np
import pytest
import torch

from embodyrl.robots.go2 import build_model
from embodyrl.robots.go2 import constants as go2
from embodyrl.sim import MujocoCpuBackend, SimBackend

HOME = torch.tensor(go2.HOME_POSE)


@pytest.fixture(scope="module")
def model():
    return build_model()


def standing(n: int) -> tuple[torch.Tensor, torch.Tensor]:
    qpos = torch.zeros(n, 19)
    qpos[:, 2] = go2.STANDING_HEIGHT + 0.01
    qpos[:, 3] = 1.0
    qpos[:, 7:] = HOME
    return qpos, torch.zeros(n, 18)


def make(model, n: int = 3, **kwargs) -> MujocoCpuBackend:
    sim = MujocoCpuBackend(model, n, go2.N_SUBSTEPS, **kwargs)
    sim.set_state(torch.arange(n), *standing(n))
    return sim


def hold(sim: MujocoCpuBackend, steps: int = 1) -> None:
    for _ in range(steps):
        sim.step(HOME.expand(sim.num_envs, -1))


def test_is_a_sim_backend(model):
    sim = make(model, n=2)
    assert isinstance(sim, SimBackend)
    assert (sim.nq, sim.nv, sim.nu, sim.n_substeps) == (19, 18, 12, go2.N_SUBSTEPS)


def test_rejects_bad_arguments(model):
    with pytest.raises(ValueError, match="num_envs"):
        MujocoCpuBackend(model, 0)
    with pytest.raises(ValueError, match="n_substeps"):
        MujocoCpuBackend(model, 2, n_substeps=0)
    with pytest.raises(ValueError, match="nope"):
        MujocoCpuBackend(model, 2, trunk_body="nope")


def test_set_state_round_trip_and_step_shapes(model):
    sim = make(model, n=3)
    qpos, qvel = standing(3)
    qpos[1, 0] = 0.5
    qvel[1, 8] = 0.25
    sim.set_state(torch.tensor([1]), qpos[1:2], qvel[1:2])
    torch.testing.assert_close(sim.qpos, qpos)
    torch.testing.assert_close(sim.qvel, qvel)
    assert sim.qpos.dtype == sim.qvel.dtype == sim.sensordata.dtype == torch.float32

    hold(sim, 4)
    assert sim.qpos.shape == (3, 19) and sim.qvel.shape == (3, 18)
    assert sim.sensordata.shape == (3, go2.N_SUBSTEPS, model.nsensordata)
    # Time runs from the reset: 4 steps of n_substeps physics steps.
    np.testing.assert_allclose(sim._state[:, 0], 4 * go2.N_SUBSTEPS * go2.SIM_DT)
    assert not sim.unstable().any()
    # The robot starts 1 cm up and lands (after 0.045 s): the feet touch the floor.
    foot_found = sim.sensordata[:, :, 12:28:4]
    assert (foot_found > 0).any()


def test_step_is_deterministic_across_thread_counts(model):
    finals = []
    for nthread in (1, 2):
        sim = make(model, n=5, nthread=nthread)
        g = torch.Generator().manual_seed(0)
        for _ in range(20):
            sim.step(HOME + 0.5 * torch.randn(5, 12, generator=g))
        finals.append((sim.qpos, sim.qvel, sim.sensordata))
    for a, b in zip(*finals, strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_torque_sensor_is_the_clamped_pd_law(model):
    sim = make(model, n=2)
    sim.set_pd_gains(torch.tensor([1]), torch.full((1, 12), 35.0), torch.full((1, 12), 0.8))
    hold(sim, 5)
    ctrl = HOME + torch.tensor([1.0, -0.6, 0.9] * 4)  # hips saturate: 35 * 1.0 > 23.7
    sim.step(ctrl.expand(2, -1))
    # sensordata of the last substep is taken at the state after the previous substep
    state = torch.from_numpy(sim._out_state[:, -2])
    q = state[:, sim._qpos_at + 7 : sim._qpos_at + 19]
    qd = state[:, sim._qvel_at + 6 : sim._qvel_at + 18]
    kp = torch.tensor([[go2.KP], [35.0]], dtype=torch.float64)
    kd = torch.tensor([[go2.KD], [0.8]], dtype=torch.float64)
    lim = torch.tensor(go2.TORQUE_LIMITS, dtype=torch.float64)
    target = torch.maximum(
        torch.minimum(ctrl.double(), torch.tensor(go2.JOINT_RANGES)[:, 1]),
        torch.tensor(go2.JOINT_RANGES)[:, 0],
    )
    expected = torch.maximum(torch.minimum(kp * (target - q) - kd * qd, lim), -lim)
    torch.testing.assert_close(sim.sensordata[:, -1, :12].double(), expected, atol=1e-4, rtol=1e-5)
    assert (sim.sensordata[:, -1, :12].abs() == lim.float()).any()  # some torque saturated


SETTERS = {
    "trunk_mass": ("set_trunk_mass", torch.tensor([11.0, 4.0])),
    "joint_ranges": ("set_joint_ranges", torch.tensor(go2.JOINT_RANGES).expand(2, -1, -1) * 0.5),
    "torque_limits": ("set_torque_limits", torch.tensor([[10.0] * 12, [5.0] * 12])),
    "pd_gains": ("set_pd_gains", (torch.full((2, 12), 30.0), torch.full((2, 12), 0.8))),
    "floor_friction": ("set_floor_friction", torch.tensor([0.3, 1.7])),
    "gravity": ("set_gravity", torch.tensor([[0.0, 0.0, -1.0], [0.5, 0.0, -2.0]])),
}


def _model_fields(m) -> dict[str, np.ndarray]:
    return {
        "body_mass": m.body_mass.copy(),
        "body_inertia": m.body_inertia.copy(),
        "jnt_range": m.jnt_range.copy(),
        "actuator_ctrlrange": m.actuator_ctrlrange.copy(),
        "actuator_forcerange": m.actuator_forcerange.copy(),
        "actuator_gainprm": m.actuator_gainprm.copy(),
        "actuator_biasprm": m.actuator_biasprm.copy(),
        "geom_friction": m.geom_friction.copy(),
        "gravity": m.opt.gravity.copy(),
    }


@pytest.mark.parametrize("name", sorted(SETTERS))
def test_setters_change_only_the_named_envs(model, name):
    sim = make(model, n=3)
    before = [_model_fields(m) for m in sim.models]
    method, values = SETTERS[name]
    ids = torch.tensor([2, 0])  # out of order: row k of the values goes to env ids[k]
    args = values if isinstance(values, tuple) else (values,)
    getattr(sim, method)(ids, *args)
    after = [_model_fields(m) for m in sim.models]
    for key in before[1]:
        np.testing.assert_array_equal(after[1][key], before[1][key], err_msg=key)
    assert any(not np.array_equal(after[2][k], before[2][k]) for k in before[2])

    m2, m0 = sim.models[2], sim.models[0]
    trunk, floor = model.body("trunk").id, model.geom("floor").id
    if name == "trunk_mass":
        assert m2.body_mass[trunk] == pytest.approx(11.0)
        assert m0.body_mass[trunk] == pytest.approx(4.0)
        ratio = 11.0 / go2.TRUNK_MASS
        np.testing.assert_allclose(m2.body_inertia[trunk], model.body_inertia[trunk] * ratio)
        np.testing.assert_array_equal(m2.body_mass[trunk + 1 :], model.body_mass[trunk + 1 :])
    elif name == "joint_ranges":
        expected = 0.5 * np.array(go2.JOINT_RANGES)
        np.testing.assert_allclose(m2.jnt_range[1:], expected, rtol=1e-6)
        np.testing.assert_allclose(m2.actuator_ctrlrange, expected, rtol=1e-6)
    elif name == "torque_limits":
        np.testing.assert_allclose(m2.actuator_forcerange, np.tile([-10.0, 10.0], (12, 1)))
        np.testing.assert_allclose(m0.actuator_forcerange, np.tile([-5.0, 5.0], (12, 1)))
    elif name == "pd_gains":
        np.testing.assert_allclose(m2.actuator_gainprm[:, 0], 30.0)
        np.testing.assert_allclose(m2.actuator_biasprm[:, :3], np.tile([0, -30.0, -0.8], (12, 1)))
    elif name == "floor_friction":
        assert m2.geom_friction[floor, 0] == pytest.approx(0.3)
        assert m0.geom_friction[floor, 0] == pytest.approx(1.7)
    elif name == "gravity":
        np.testing.assert_allclose(m2.opt.gravity, [0.0, 0.0, -1.0])
        np.testing.assert_allclose(m0.opt.gravity, [0.5, 0.0, -2.0])
    # The compiled nominal model itself is never modified.
    np.testing.assert_array_equal(_model_fields(model)["gravity"], [0.0, 0.0, -9.81])
    assert model.body_mass[trunk] == pytest.approx(go2.TRUNK_MASS)


def test_push_adds_world_velocity_to_chosen_envs(model):
    sim = make(model, n=3)
    hold(sim, 5)
    before = sim.qvel.clone()
    sim.push(torch.tensor([1]), torch.tensor([[1.0, -0.5, 0.25]]))
    delta = sim.qvel - before
    torch.testing.assert_close(delta[1, :3], torch.tensor([1.0, -0.5, 0.25]))
    assert (delta[1, 3:] == 0).all() and (delta[[0, 2]] == 0).all()


# ------------------------------------------------------------------------------- blow-ups
class _CorruptingRunner:
    """Wraps ``mujoco.rollout.Rollout``; writes NaN into one env's final state."""

    def __init__(self, inner, env: int) -> None:
        self.inner, self.env = inner, env

    def rollout(self, *args, state, **kwargs):
        self.inner.rollout(*args, state=state, **kwargs)
        state[self.env, -1, 5] = np.nan


def test_healthy_step_is_not_unstable(model):
    sim = make(model, n=3)
    hold(sim, 3)
    assert sim.unstable().tolist() == [False, False, False]


def test_detects_non_finite_state(model):
    sim = make(model, n=3)
    sim._runner = _CorruptingRunner(sim._runner, env=2)
    hold(sim)
    assert sim.unstable().tolist() == [False, False, True]


def test_detects_mujoco_auto_reset_by_time(model):
    sim = make(model, n=3)
    hold(sim)
    sim._state[1, sim._qpos_at + 8] = np.nan  # MuJoCo resets this MjData with a warning
    hold(sim)
    assert np.isfinite(sim._state).all()  # the reset leaves a finite state: only time tells
    assert sim.unstable().tolist() == [False, True, False]
    sim.set_state(torch.tensor([1]), *standing(1))  # a reset clears the flag
    assert not sim.unstable().any()
    hold(sim)
    assert not sim.unstable().any()


def test_detects_joint_speed_above_cap(model):
    fast = make(model, n=2, max_joint_speed=1.0)
    default = make(model, n=2)
    kick = torch.tensor(go2.HOME_POSE) + torch.tensor([0.0, 1.0, 0.0] * 4)
    for sim in (fast, default):
        sim.step(torch.stack([HOME, kick]))
    assert fast.unstable().tolist() == [False, True]
    assert not default.unstable().any()


def test_detects_runaway_base(model):
    sim = make(model, n=3)
    sim._state[0, sim._qvel_at] = 1e9  # trunk at 1e9 m/s: finite, no MuJoCo warning
    sim._state[2, sim._qvel_at + 8] = 1e9  # a joint at 1e9 rad/s
    hold(sim)
    assert sim.unstable().tolist() == [True, False, True]


def test_recording_captures_each_step_and_replay_leaves_the_state_alone(model):
    sim = make(model, n=2)
    ctrl = HOME.expand(2, -1) + 0.2
    with sim.recording() as calls:
        hold(sim)
        sim.step(ctrl)
    hold(sim)  # outside the block: not recorded
    assert len(calls) == 2
    np.testing.assert_allclose(calls[1][1][:, 0], ctrl.double().numpy(), rtol=1e-6)
    assert calls[1][1].shape == (2, go2.N_SUBSTEPS, 12)
    qpos, sensors = sim.qpos.clone(), sim.sensordata.clone()
    sim.replay(calls)
    assert torch.equal(sim.qpos, qpos) and torch.equal(sim.sensordata, sensors)


def test_state_dict_round_trip_continues_identically(model):
    a = make(model, n=2)
    hold(a, 3)
    state = a.state_dict()
    b = make(model, n=2)
    b.load_state_dict(state)
    hold(a, 2)
    hold(b, 2)
    assert torch.equal(a.qpos, b.qpos) and torch.equal(a.qvel, b.qvel)
    with pytest.raises(ValueError, match="does not fit"):
        make(model, n=3).load_state_dict(state)
