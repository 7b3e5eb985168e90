"""The MuJoCo Warp backend on Warp's CPU device against the C backend, on the same model,
bodies and controls: the same physics (state within a stated tolerance for the first second,
the same contacts), every setter changing the same model fields and the same motion, per-world
blow-ups, exact resume, the env and one PPO iteration on top of it, and no host reads.

Warp compiles its kernels on first use (about 100 s on 2 cores, cached under ~/.cache/warp):
every Warp test lives in this module and shares module-scoped backends, so a test run pays it
once. ``-m "not warp"`` leaves them out.
"""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import math

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from embodyrl.envs import Go2Env, Go2EnvConfig
from embodyrl.envs.body import GO2_NOMINAL, scaled_joint_range
from embodyrl.robots.go2 import build_model
from embodyrl.robots.go2 import constants as go2
from embodyrl.sim import MujocoCpuBackend, SimBackend
from tests.sim.host_reads import HostReads
from tests.sim.test_mujoco_cpu import SETTERS, _model_fields, standing
from tests.sim.warp_trainer import smoke_trainer

pytest.importorskip("mujoco_warp", reason="the warp extra is not installed")
from embodyrl.sim.mujoco_warp import MujocoWarpBackend  # noqa: E402

pytestmark = pytest.mark.warp

N = 4
HOME = torch.tensor(go2.HOME_POSE)
RANGES = torch.tensor(go2.JOINT_RANGES)
ALL = torch.arange(N)
#: Agreement over the first second (50 control steps) on these bodies and controls, as stated
#: (measured: |dqpos| <= 1.1e-6, |dqvel| <= 1.9e-5; float32 MJWarp against float64 MuJoCo C).
QPOS_TOL, QVEL_TOL = 1e-5, 1e-3
#: ... and every sensor of every substep (torques N m, contact forces N; measured <= 0.04).
SENSOR_TOL = 0.1


@pytest.fixture(scope="module")
def model():
    return build_model()


@pytest.fixture(scope="module")
def backends(model):
    """(warp, cpu): one of each for the whole module (Warp compiles once per process)."""
    return MujocoWarpBackend(model, N, go2.N_SUBSTEPS), MujocoCpuBackend(
        model, N, go2.N_SUBSTEPS, nthread=1
    )


def nominal(sim: SimBackend) -> None:
    """Every world back to the nominal Go2, standing 1 cm above the floor."""
    one = {k: v.expand(N, *v.shape) for k, v in GO2_NOMINAL.items()}
    sim.set_trunk_mass(ALL, one["trunk_mass"])
    sim.set_joint_ranges(ALL, one["joint_range"])
    sim.set_torque_limits(ALL, one["torque_limit"])
    sim.set_pd_gains(ALL, one["kp"], one["kd"])
    sim.set_floor_friction(ALL, one["friction"])
    sim.set_gravity(ALL, one["gravity"])
    sim.set_state(ALL, *standing(N))


@pytest.fixture
def pair(backends):
    for sim in backends:
        nominal(sim)
    return backends


def varied_bodies(sim: SimBackend) -> None:
    """A different body per world: nominal; +5 kg with a locked FR leg and stiffer gains; a
    weaker, tilted-gravity world on 1.5 friction; +2 kg with FL at 0.3 of its range."""
    trunk = torch.tensor([0.0, 5.0, 0.0, 2.0]) + go2.TRUNK_MASS
    scale = torch.ones(N, 12)
    scale[1, 0:3], scale[3, 3:6] = 0.0, 0.3
    sim.set_trunk_mass(ALL, trunk)
    sim.set_joint_ranges(ALL, scaled_joint_range(RANGES, HOME, scale), clamp_targets=False)
    kp, kd = torch.tensor([20.0, 30.0, 20.0, 25.0]), torch.tensor([0.5, 0.8, 0.5, 0.4])
    sim.set_pd_gains(ALL, kp[:, None].expand(N, 12), kd[:, None].expand(N, 12))
    strength = torch.tensor([1.0, 1.0, 0.5, 1.0])[:, None]
    sim.set_torque_limits(ALL, torch.tensor(go2.TORQUE_LIMITS) * strength)
    sim.set_floor_friction(ALL, torch.tensor([1.0, 0.5, 1.5, 0.7]))
    gravity = torch.tensor([[0, 0, -9.81], [0, 0, -9.81], [0.5, 0, -9.0], [0, 0, -9.81]])
    sim.set_gravity(ALL, gravity)


def gait(step: int, phase: torch.Tensor, amplitude: float = 0.25) -> torch.Tensor:
    """Joint targets [N, 12]: sinusoids at 1.5 Hz around the home pose."""
    return HOME + amplitude * torch.sin(2 * math.pi * 1.5 * step * 0.02 + phase)


def feet_down(sim: SimBackend) -> torch.Tensor:
    """Bool [N, substeps, 4]: each foot's floor contact in every substep of the last step."""
    return sim.sensordata[:, :, 12:28:4] > 0


def run_both(pair, steps: int, phase: torch.Tensor):
    """Step both backends with the same targets; per step and world the worst |dqpos|,
    |dqvel| and |dsensordata| (all substeps) and the share of foot contacts (4 feet x all
    substeps) that agreed."""
    warp, cpu = pair
    dq, dv, ds, same_feet = [], [], [], []
    for k in range(steps):
        ctrl = gait(k, phase)
        warp.step(ctrl)
        cpu.step(ctrl)
        dq.append((warp.qpos - cpu.qpos).abs().amax(1))
        dv.append((warp.qvel - cpu.qvel).abs().amax(1))
        ds.append((warp.sensordata - cpu.sensordata).abs().amax((1, 2)))
        same_feet.append((feet_down(warp) == feet_down(cpu)).float().mean((1, 2)))
    return torch.stack(dq), torch.stack(dv), torch.stack(ds), torch.stack(same_feet)


# --------------------------------------------------------------------------- the backend
def test_is_a_sim_backend_with_float32_views(pair):
    warp, _ = pair
    assert isinstance(warp, SimBackend)
    assert (warp.nq, warp.nv, warp.nu, warp.n_substeps) == (19, 18, 12, go2.N_SUBSTEPS)
    warp.step(HOME.expand(N, -1))
    assert warp.qpos.shape == (N, 19) and warp.qvel.shape == (N, 18)
    assert warp.sensordata.shape == (N, go2.N_SUBSTEPS, 37)
    assert warp.qpos.dtype == warp.sensordata.dtype == torch.float32
    # Reads are copies: a caller keeping one does not see the next step.
    kept = warp.qpos
    warp.step(HOME.expand(N, -1))
    assert not torch.equal(kept, warp.qpos)


def test_rejects_bad_arguments(model):
    with pytest.raises(ValueError, match="num_envs"):
        MujocoWarpBackend(model, 0)
    with pytest.raises(ValueError, match="'nope'"):
        MujocoWarpBackend(model, 2, trunk_body="nope")
    with pytest.raises(ValueError, match="Warp device 'cuda:7'"):
        MujocoWarpBackend(model, 2, device="cuda:7")


def test_first_second_agrees_with_the_c_backend(pair):
    for sim in pair:
        varied_bodies(sim)
    phase = torch.rand(N, 12, generator=torch.Generator().manual_seed(0)) * 2 * math.pi
    dq, dv, ds, same_feet = run_both(pair, 50, phase)
    assert dq.max() < QPOS_TOL, dq.amax(0)
    assert dv.max() < QVEL_TOL, dv.amax(0)
    assert ds.max() < SENSOR_TOL, ds.amax(0)
    assert (same_feet == 1).all()
    # The bodies differ: the worlds themselves do not move alike.
    assert (pair[0].qpos[1:, 2] - pair[0].qpos[0, 2]).abs().min() > 1e-3


def test_longer_rollouts_end_the_same(pair):
    """Five seconds: a world may drift apart after a contact event resolved differently
    (float32 against float64; measured: world 0 from 3.3 s, 0.055 rad by 5 s, the others
    within 1e-5), the outcome does not (measured: foot contacts agree in >= 97 % of substeps, trunk
    heights within 3 mm)."""
    for sim in pair:
        varied_bodies(sim)
    phase = torch.rand(N, 12, generator=torch.Generator().manual_seed(1)) * 2 * math.pi
    *_, same_feet = run_both(pair, 250, phase)
    warp, cpu = pair
    assert (same_feet.mean(0) > 0.9).all(), same_feet.mean(0)
    torch.testing.assert_close(warp.qpos[:, 2], cpu.qpos[:, 2], atol=0.01, rtol=0)
    upright = lambda q: q[:, 3] ** 2 + q[:, 6] ** 2 - q[:, 4] ** 2 - q[:, 5] ** 2  # noqa: E731
    assert torch.equal(upright(warp.qpos) > 0.5, upright(cpu.qpos) > 0.5)


@pytest.mark.parametrize("name", sorted(SETTERS))
def test_setters_write_the_same_fields_as_the_c_backend(pair, name):
    method, values = SETTERS[name]
    ids = torch.tensor([2, 0])  # out of order: row k of the values goes to world ids[k]
    args = values if isinstance(values, tuple) else (values,)
    for sim in pair:
        getattr(sim, method)(ids, *args)
    warp, cpu = pair
    for world in range(N):
        got, want = _model_fields(warp.env_model(world)), _model_fields(cpu.env_model(world))
        for key in want:
            np.testing.assert_allclose(got[key], want[key], rtol=1e-6, atol=1e-6, err_msg=key)
    nominal_fields = _model_fields(cpu.env_model(1))
    changed = _model_fields(warp.env_model(2))
    assert any(not np.array_equal(changed[k], nominal_fields[k]) for k in changed)


def test_heavier_trunks_sink_the_same(pair):
    extra = torch.tensor([0.0, 2.0, 4.0, 7.0])
    heights = []
    for sim in pair:
        sim.set_trunk_mass(ALL, go2.TRUNK_MASS + extra)
        for _ in range(50):
            sim.step(HOME.expand(N, -1))
        heights.append(sim.qpos[:, 2])
    warp, cpu = heights
    torch.testing.assert_close(warp, cpu, atol=1e-4, rtol=0)
    assert (warp.diff() < -1e-3).all(), warp  # heavier sinks lower, in order


def test_a_locked_joint_stays_put_in_both(pair):
    scale = torch.ones(N, 12)
    scale[:, 1] = 0.0  # every world's FR thigh locked at home
    ranges = scaled_joint_range(RANGES, HOME, scale)
    ctrl = HOME.expand(N, -1).clone()
    ctrl[:, 1] += torch.tensor([1.0, -1.0, 0.5, -0.5])  # targets pushing it away
    for sim in pair:
        sim.set_joint_ranges(ALL, ranges, clamp_targets=False)
        for _ in range(50):
            sim.step(ctrl)
    for sim in pair:
        assert (sim.qpos[:, 8] - HOME[1]).abs().max() < 0.02
    torch.testing.assert_close(pair[0].qpos[:, 8], pair[1].qpos[:, 8], atol=1e-4, rtol=0)
    free = pair[0]
    nominal(free)
    for _ in range(10):
        free.step(ctrl)
    assert (free.qpos[:, 8] - HOME[1]).abs().min() > 0.1  # unlocked, it follows the targets


def test_push_adds_world_velocity_to_chosen_worlds(pair):
    warp, _ = pair
    warp.step(HOME.expand(N, -1))
    before = warp.qvel
    warp.push(torch.tensor([1]), torch.tensor([[1.0, -0.5, 0.25]]))
    delta = warp.qvel - before
    torch.testing.assert_close(delta[1, :3], torch.tensor([1.0, -0.5, 0.25]))
    assert (delta[1, 3:] == 0).all() and (delta[[0, 2, 3]] == 0).all()


def test_a_blown_up_world_is_flagged_reset_and_leaves_the_others_alone(pair):
    warp, _ = pair
    warp.step(HOME.expand(N, -1))
    start = warp.state_dict()
    warp.step(HOME.expand(N, -1))
    clean = warp.qpos
    warp.load_state_dict(start)
    warp._qvel[1, 8] = float("nan")
    warp._qvel[3, 0] = 1e9  # a runaway base: finite, yet no physics
    warp.step(HOME.expand(N, -1))
    assert warp.unstable().tolist() == [False, True, False, True]
    healthy = torch.tensor([0, 2])
    assert torch.equal(warp.qpos[healthy], clean[healthy])  # worlds do not share a step
    warp.set_state(torch.tensor([1, 3]), *standing(2))
    assert not warp.unstable().any()
    warp.step(HOME.expand(N, -1))
    assert not warp.unstable().any() and torch.isfinite(warp.qpos).all()


def test_state_dict_round_trip_continues_identically(pair, model):
    warp, _ = pair
    for _ in range(3):
        warp.step(HOME.expand(N, -1) + 0.1)
    state = warp.state_dict()
    warp.step(HOME.expand(N, -1))
    warp.step(HOME.expand(N, -1))
    expected = warp.qpos, warp.qvel, warp.sensordata
    warp.load_state_dict(state)
    warp.step(HOME.expand(N, -1))
    warp.step(HOME.expand(N, -1))
    for got, want in zip((warp.qpos, warp.qvel, warp.sensordata), expected, strict=True):
        assert torch.equal(got, want)
    with pytest.raises(ValueError, match="does not fit"):
        MujocoWarpBackend(model, N + 1).load_state_dict(state)
    with pytest.raises(ValueError, match="lacks"):
        warp.load_state_dict(pair[1].state_dict())


# ------------------------------------------------------------------------- host reads
def test_the_backend_never_reads_to_the_host(pair):
    """Warp's CPU device shares host memory, so a copy costs nothing here; what is checked is
    that no call that would copy or synchronise on CUDA is made: stepping, reading, resetting,
    setting a body and pushing all stay torch/Warp ops on the device."""
    warp, _ = pair
    ids, start, mass = torch.tensor([1, 3]), standing(2), torch.tensor([8.0, 9.0])
    every, start_all = torch.tensor([True, False, True, False]), standing(N)
    with HostReads() as reads:
        for _ in range(3):
            warp.step(HOME.expand(N, -1))
            warp.qpos, warp.qvel, warp.sensordata, warp.unstable()
        warp.set_state(ids, *start)
        warp.reset_where(every, *start_all)
        warp.set_trunk_mass(ids, mass)
        warp.set_joint_ranges(ids, RANGES.expand(2, -1, -1), clamp_targets=False)
        warp.push(ids, torch.ones(2, 3))
    assert reads.calls == {}
    with HostReads() as reads:  # the counter does see a host read
        float(warp.qpos[0, 2])
    assert reads.calls


# -------------------------------------------------------------------- the env on Warp
@pytest.fixture(scope="module")
def envs():
    """(Go2Env on Warp, Go2Env on the C engine), 2 envs each, the same seed."""
    warp = Go2Env(num_envs=2, seed=3, cfg=Go2EnvConfig(backend="warp"))
    return warp, Go2Env(num_envs=2, seed=3, nthread=1)


def test_env_on_warp_passes_check_env_specs(envs):
    warp, _ = envs
    assert isinstance(warp.sim, MujocoWarpBackend)
    check_env_specs(warp, seed=0)


def test_env_on_warp_observes_what_the_c_engine_env_does(envs):
    actions = 0.3 * torch.randn(20, 2, 12, generator=torch.Generator().manual_seed(2))
    outs = []
    for env in envs:
        env.set_seed(5)
        env.set_embodiment([1], trunk_mass=go2.TRUNK_MASS + 4.0)
        td = env.reset()
        steps = []
        for a in actions:
            td["action"] = a
            td = env.step(td)
            steps.append(td["next"].clone())
            td = td["next"]
        outs.append(torch.stack(steps))
    warp, cpu = outs
    for key in ("joint_state", "body_state", "privileged"):
        torch.testing.assert_close(warp[key], cpu[key], atol=1e-3, rtol=1e-3, msg=key)
    torch.testing.assert_close(warp["reward"], cpu["reward"], atol=1e-4, rtol=1e-3)
    assert torch.equal(warp["done"], cpu["done"])
    assert torch.equal(warp["foot_contact"], cpu["foot_contact"])


def test_env_host_reads_per_step_do_not_grow_with_the_number_of_envs(envs):
    """The CPU path's host reads (its ``bool(mask.any())`` branches) are a fixed few per
    step, the same at 2 and 4 envs: no per-env Python loop, no copy. (The sync-free path has
    none at all: test_mujoco_warp_sync_free.py.)"""
    counts = []
    for env in (envs[0], Go2Env(num_envs=4, seed=3, cfg=Go2EnvConfig(backend="warp"))):
        assert not env.sync_free  # "auto" on the CPU
        td = env.rand_step(env.reset())
        with HostReads() as reads:
            for _ in range(3):
                td = env.rand_step(td["next"])
        assert not {"cpu", "numpy", "item", "tolist", "to_device"} & set(reads.calls)
        counts.append(reads.calls)
    assert counts[0] == counts[1]


def test_one_ppo_iteration_runs_on_warp(tmp_path):
    threads = torch.get_num_threads()
    try:
        trainer = smoke_trainer(tmp_path, "total_frames=64")
        assert isinstance(trainer.env.base_env.sim, MujocoWarpBackend)
        metrics = trainer.train()
    finally:
        torch.set_num_threads(threads)
    assert trainer.counters["iteration"] == 1 and trainer.counters["frames"] == 64
    losses = [v for k, v in metrics.items() if k.startswith("loss/")]
    assert losses and all(math.isfinite(v) for v in losses)
