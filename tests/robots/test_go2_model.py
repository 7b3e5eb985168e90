"""Tests of the Go2 MJCF model: names and order, masses, sensors, and standing under PD."""

from __future__ import annotations

import embodyrl  # noqa: F401  (before mujoco: sets MUJOCO_GL)

# isort: split
import mujoco
import numpy as np
import pytest

from embodyrl.robots import go2
from embodyrl.robots.go2 import constants as C
from embodyrl.robots.go2.model import (
    FOOT_CONTACT_DIM,
    attach_payload,
    build_mjcf,
    build_model,
    home_qpos,
    reset_to_home,
    sensor_slice,
    termination_bodies,
)

STIFF = dict(kp=50.0, kd=1.0)
SIM_SECONDS = 5.0


def _simulate(model: mujoco.MjModel, seconds: float = SIM_SECONDS) -> dict[str, np.ndarray]:
    """Hold ctrl = HOME_POSE from the home state; record height, gravity z and sensordata."""
    data = mujoco.MjData(model)
    reset_to_home(model, data)
    trunk = model.body("trunk").id
    n = int(round(seconds / model.opt.timestep))
    height = np.empty(n)
    gravity_z = np.empty(n)
    sensors = np.empty((n, model.nsensordata))
    for i in range(n):
        mujoco.mj_step(model, data)
        height[i] = data.qpos[2]
        # Projected gravity in the trunk frame: R^T (0, 0, -1); its z is -R[2, 2].
        gravity_z[i] = -data.xmat[trunk][8]
        sensors[i] = data.sensordata
    return {"height": height, "gravity_z": gravity_z, "sensors": sensors}


def _with_trunk_mass_offset(model: mujoco.MjModel, extra: float) -> mujoco.MjModel:
    trunk = model.body("trunk").id
    ratio = (model.body_mass[trunk] + extra) / model.body_mass[trunk]
    model.body_mass[trunk] *= ratio
    model.body_inertia[trunk] *= ratio
    return model


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return build_model()


@pytest.fixture(scope="module")
def stiff_run() -> tuple[mujoco.MjModel, dict[str, np.ndarray]]:
    m = build_model(**STIFF)
    return m, _simulate(m)


def _calf_torque_columns(m: mujoco.MjModel) -> list[int]:
    return [sensor_slice(m, f"{leg}_calf_torque").start for leg in C.LEG_NAMES]


# ------------------------------------------------------------------------------------ constants
def test_constants_shapes_and_consistency():
    assert C.JOINT_NAMES[:4] == ("FL_hip", "FL_thigh", "FL_calf", "FR_hip")
    assert len(C.JOINT_NAMES) == C.NUM_JOINTS == 12
    assert len(C.HOME_POSE) == len(C.JOINT_RANGES) == len(C.TORQUE_LIMITS) == 12
    for q, (lo, hi) in zip(C.HOME_POSE, C.JOINT_RANGES, strict=True):
        assert lo < q < hi
    assert C.JOINT_RANGES[1] == C.FRONT_THIGH_RANGE and C.JOINT_RANGES[7] == C.REAR_THIGH_RANGE
    assert C.TORQUE_LIMITS[:3] == (23.7, 23.7, 45.43)
    assert abs(C.TOTAL_MASS - (C.TRUNK_MASS + 4 * C.LEG_MASS)) < 1e-3
    assert 0.28 < C.STANDING_HEIGHT < 0.30
    assert abs(C.SIM_DT * C.N_SUBSTEPS - 0.02) < 1e-12


# ------------------------------------------------------------------------------- structure
def test_compiles_with_expected_sizes(model):
    assert (model.nq, model.nv, model.nu) == (19, 18, 12)
    assert model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.opt.timestep == C.SIM_DT
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_joint_and_actuator_order_match_joint_names(model):
    hinge = mujoco.mjtJoint.mjJNT_HINGE
    names = tuple(model.joint(i).name for i in range(1, model.njnt))
    assert names == C.JOINT_NAMES
    assert all(model.jnt_type[i] == hinge for i in range(1, model.njnt))
    # qpos / dof addresses are contiguous after the free joint, in JOINT_NAMES order.
    np.testing.assert_array_equal(model.jnt_qposadr[1:], np.arange(7, 19))
    np.testing.assert_array_equal(model.jnt_dofadr[1:], np.arange(6, 18))
    for kind, axis in zip(C.JOINT_KINDS, ((1, 0, 0), (0, 1, 0), (0, 1, 0)), strict=True):
        for leg in C.LEG_NAMES:
            np.testing.assert_array_equal(model.joint(f"{leg}_{kind}").axis, axis)
    np.testing.assert_allclose(model.jnt_range[1:], np.array(C.JOINT_RANGES))
    assert model.jnt_limited[1:].all()

    act_names = tuple(model.actuator(i).name for i in range(model.nu))
    assert act_names == C.JOINT_NAMES
    for i, name in enumerate(C.JOINT_NAMES):
        assert model.actuator_trnid[i, 0] == model.joint(name).id


def test_actuators_are_pd_servos_with_limits():
    m = build_model(kp=33.0, kd=0.7)
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], 33.0)
    np.testing.assert_allclose(m.actuator_biasprm[:, :3], np.tile([0.0, -33.0, -0.7], (12, 1)))
    np.testing.assert_allclose(m.actuator_ctrlrange, np.array(C.JOINT_RANGES))
    limits = np.array(C.TORQUE_LIMITS)
    np.testing.assert_allclose(m.actuator_forcerange, np.stack([-limits, limits], axis=1))
    assert m.actuator_ctrllimited.all() and m.actuator_forcelimited.all()


def test_total_mass(model):
    assert model.body_subtreemass[model.body("trunk").id] == pytest.approx(15.206, abs=0.01)
    assert model.body_mass[model.body("trunk").id] == pytest.approx(C.TRUNK_MASS)


def test_names_exist(model):
    for leg in C.LEG_NAMES:
        for part in ("hip", "thigh", "calf"):
            model.body(f"{leg}_{part}")
        model.geom(f"{leg}_foot")
    model.body("trunk")
    model.geom("floor")
    np.testing.assert_allclose(model.site("imu").pos, C.IMU_POS)
    model.site("payload")
    model.keyframe("home")


def test_sensor_names_and_layout(model):
    expected = (
        [f"{j}_torque" for j in C.JOINT_NAMES]
        + [f"{leg}_foot_contact" for leg in C.LEG_NAMES]
        + [f"{b}_contact" for b in termination_bodies()]
    )
    assert [model.sensor(i).name for i in range(model.nsensor)] == expected
    assert model.nsensordata == 12 + 4 * FOOT_CONTACT_DIM + 9
    adr = 0
    for name in expected:
        s = sensor_slice(model, name)
        assert s.start == adr
        adr = s.stop
    assert adr == model.nsensordata
    assert sensor_slice(model, "FL_foot_contact") == slice(12, 16)
    with pytest.raises(KeyError):
        sensor_slice(model, "nope")


def test_collision_filter(model):
    floor = model.geom("floor").id
    robot = [g for g in range(model.ngeom) if g != floor]

    def collides(a: int, b: int) -> bool:
        ct, ca = model.geom_contype, model.geom_conaffinity
        return bool((ct[a] & ca[b]) or (ct[b] & ca[a]))

    assert not any(collides(a, b) for a in robot for b in robot if a < b)
    colliding = {model.geom(g).name for g in robot if collides(g, floor)}
    assert {f"{leg}_foot" for leg in C.LEG_NAMES} <= colliding
    assert {"trunk_geom", "head_cylinder", "head_sphere"} <= colliding
    assert {f"{leg}_{p}_geom" for leg in C.LEG_NAMES for p in ("hip", "thigh")} <= colliding
    assert not any(name.endswith("calf_geom") for name in colliding)
    np.testing.assert_allclose(model.geom("FL_foot").friction, (0.8, 0.02, 0.01))
    np.testing.assert_allclose(model.geom("trunk_geom").friction[0], 0.6)
    # The floor wins friction mixing, so randomising its friction changes every contact.
    assert model.geom_priority[floor] > model.geom_priority[robot].max()


def test_home_state_puts_feet_on_floor(model):
    data = mujoco.MjData(model)
    np.testing.assert_allclose(model.key("home").qpos, home_qpos())
    np.testing.assert_allclose(model.key("home").ctrl, C.HOME_POSE)
    data.qpos[:] = home_qpos()
    mujoco.mj_kinematics(model, data)
    for leg in C.LEG_NAMES:
        bottom = data.geom_xpos[model.geom(f"{leg}_foot").id][2] - C.FOOT_RADIUS
        assert bottom == pytest.approx(0.0, abs=1e-9)


def test_attach_payload_adds_mass_without_dofs():
    root = build_mjcf()
    attach_payload(root, mass=3.0)
    m = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    assert m.nq == 19
    total = m.body_subtreemass[m.body("trunk").id]
    assert total == pytest.approx(C.TRUNK_MASS + 4 * C.LEG_MASS + 3.0)


def test_package_exports():
    assert go2.JOINT_NAMES == C.JOINT_NAMES
    assert callable(go2.build_model) and callable(go2.build_mjcf)
    assert go2.constants is C


# ------------------------------------------------------------------------------- dynamics
def test_stiff_pd_holds_home_pose(stiff_run):
    m, run = stiff_run
    assert run["height"].min() > 0.22 and run["height"].max() < 0.32
    assert run["gravity_z"].max() < -0.95
    sensors = run["sensors"]
    for body in termination_bodies():
        assert (sensors[:, sensor_slice(m, f"{body}_contact")] == 0).all(), body
    settled = sensors[-1]
    weight = -m.opt.gravity[2] * m.body_subtreemass[m.body("trunk").id]
    normal = 0.0
    for leg in C.LEG_NAMES:
        found, _, _, fz = settled[sensor_slice(m, f"{leg}_foot_contact")]
        assert found > 0 and fz > 0, leg
        normal += fz
    assert normal == pytest.approx(weight, rel=0.05)


def test_torque_within_force_range(stiff_run):
    m, run = stiff_run
    torques = run["sensors"][:, :12]
    assert (np.abs(torques) <= np.array(C.TORQUE_LIMITS) + 1e-9).all()


def test_nominal_gains_sag_lower_than_stiff(stiff_run):
    _, stiff = stiff_run
    m = build_model()  # Kp 20, Kd 0.5, zero action (ctrl = HOME_POSE)
    nominal = _simulate(m, seconds=2.0)
    assert nominal["height"][-1] < stiff["height"][-1]
    torques = nominal["sensors"][:, :12]
    assert (np.abs(torques) <= np.array(C.TORQUE_LIMITS) + 1e-9).all()


def test_trunk_mass_offset_lowers_height_and_raises_knee_torque(stiff_run):
    m0, base = stiff_run
    m1 = _with_trunk_mass_offset(build_model(**STIFF), extra=5.0)
    heavy = _simulate(m1)
    last = slice(-200, None)  # the final second, settled
    assert heavy["height"][last].mean() < base["height"][last].mean()
    cols = _calf_torque_columns(m0)
    calf0 = np.abs(base["sensors"][last][:, cols]).mean()
    calf1 = np.abs(heavy["sensors"][last][:, cols]).mean()
    assert calf1 > calf0
    torques = heavy["sensors"][:, :12]
    assert (np.abs(torques) <= np.array(C.TORQUE_LIMITS) + 1e-9).all()
