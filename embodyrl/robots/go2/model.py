"""The Unitree Go2 MJCF model, assembled with ``dm_control.mjcf`` from primitive geoms.

Names (see ``docs/interfaces.md``): bodies ``trunk``, ``{leg}_hip``, ``{leg}_thigh``,
``{leg}_calf``; hinge joints and actuators ``{leg}_{hip,thigh,calf}`` in ``JOINT_NAMES``
order (after the trunk's free joint ``root``); foot geoms ``{leg}_foot``; floor geom ``floor``;
sites ``imu`` and ``payload``; keyframe ``home``.

Modelling choices
-----------------
* Inertia: each body gets its mass, centre of mass and *diagonal* inertia from the published
  table, expressed in the body frame. The Menagerie model rotates the principal axes
  (inertial ``quat``); ignoring that rotation is a deliberate simplification.
* Joints: armature 0.01 and frictionloss 0.2 (Menagerie values); passive damping
  ``JOINT_DAMPING`` = 0.1 instead of Menagerie's 2. The PD servo's own Kd (0.5 nominal) is the
  damping the paper's controller specifies; a passive damping of 2 would dominate it (4x Kd)
  and make the nominal robot far more sluggish than the controller intends. 0.1 stands for a
  small motor/gearbox viscous loss and keeps the joints well-behaved when Kd is randomised low.
* Actuators: ``general`` position servos, force = Kp * (ctrl - q) - Kd * qdot, i.e.
  ``gainprm[0] = Kp``, ``biasprm = (0, -Kp, -Kd)``, computed by MuJoCo at every physics step;
  ``forcerange`` = +-torque limit, ``ctrlrange`` = joint range (targets are clamped).
* Collision (for speed): robot geoms use ``contype=0, conaffinity=1`` and the floor
  ``contype=1, conaffinity=1``, so robot geoms touch the floor (and any default 1/1 object)
  but never each other. Only feet, trunk (box and head), hips and thighs collide; calves are
  visual. The floor has ``priority=1``, so every robot-floor contact uses the floor's friction
  (MuJoCo would otherwise take the element-wise max of the two geoms): the ground friction
  is then one number per env that embodiment randomisation can set (0.05-2.0). The robot
  geoms' own coefficients (feet 0.8, others 0.6) are kept for contacts with other objects.
  All contacts use ``condim=3``: the feet's torsional/rolling coefficients (0.02, 0.01) are
  stored in ``geom_friction`` but do not act unless a caller raises ``geom_condim`` to 6.
* Solver: Newton, pyramidal cone, ``iterations=10``, ``ls_iterations=10``, implicitfast
  integrator (treats the servo's -Kd * qdot and the joint damping implicitly). Newton
  converged in at most 9 iterations under random targets at Kp 20, and 4..100 iterations gave
  the same standing height to 1e-5 m, so the cap costs nothing and only bounds bad steps.
  Constraint islands are disabled (``flag island="disable"``): one robot on a static floor
  is a single island, and skipping the island search saves about 7% per step.
* Sensors are evaluated inside ``mj_step`` before integration: after a step, sensordata
  describes the state at the start of that step (as usual in MuJoCo).
* Measured, holding ctrl = HOME_POSE from the home state (settled trunk height): Kp 50 /
  Kd 1: 0.257 m; Kp 35 / Kd 0.5: 0.230 m; Kp 20 / Kd 0.5: 0.193 m, pitched nose-up with the
  rear thigh geoms (knees) on the floor within 1 s, i.e. a termination contact.

Sensor data layout (``data.sensordata``, 37 values, in this order)
------------------------------------------------------------------
* ``{joint}_torque``: 12 x 1, ``actuatorfrc`` of each actuator (N m, after force clamping),
  canonical joint order, at sensordata[0:12].
* ``{leg}_foot_contact``: 4 x 4, a ``contact`` sensor between the floor (``geom1``) and the
  foot (``geom2``) with ``data="found force"``, ``reduce="netforce"``: [found, fx, fy, fz].
  ``found`` is the number of foot-floor contacts (> 0 means contact; 0 or 1 for a sphere on a
  plane); (fx, fy, fz) is the net force the floor exerts on the foot, in the world frame, so
  on flat ground fz >= 0 is the normal force (N) and (fx, fy) the friction force.
  All four are 0 without contact. At sensordata[12:28].
* ``trunk_contact``, then ``{leg}_hip_contact``, ``{leg}_thigh_contact`` per leg: 9 x 1
  ``contact`` sensors of that body's geoms vs floor, ``data="found"`` (number of contacts),
  at sensordata[28:37]. Use :func:`sensor_slice` rather than the offsets.
"""

from __future__ import annotations

# Importing this module runs embodyrl/__init__.py first (it sets MUJOCO_GL before mujoco
# picks a GL backend); dm_control comes without its renderer (embodyrl/gl.py: EGL + triton).
import mujoco
import numpy as np

from embodyrl.gl import import_mjcf
from embodyrl.robots.go2 import constants as C

mjcf = import_mjcf()

# Collision bitmasks.
FLOOR_CONTYPE, FLOOR_CONAFFINITY = 1, 1
JOINT_LIMIT_SOLREF = (2 * C.SIM_DT, 1.0)
JOINT_LIMIT_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 0, 1

FOOT_FRICTION = (0.8, 0.02, 0.01)
BODY_FRICTION = (0.6, 0.005, 0.0001)
FLOOR_FRICTION = (1.0, 0.005, 0.0001)

SOLVER_ITERATIONS = 10
SOLVER_LS_ITERATIONS = 10

FOOT_CONTACT_DATA = "found force"
"""``data`` of the foot contact sensors: [found (count), fx, fy, fz] (floor on foot, world)."""
FOOT_CONTACT_DIM = 4

FREE_JOINT_NAME = "root"
"""Name of the trunk's free joint (qpos[0:7], qvel[0:6])."""

_QUAT_Y_TO_Z = (np.sqrt(0.5), np.sqrt(0.5), 0.0, 0.0)  # rotate +90 deg about x: cylinder axis -> y
_QUAT_X_TO_Z = (np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0)  # rotate +90 deg about y: box x -> z

_RGBA_TRUNK = (0.25, 0.25, 0.28, 1.0)
_RGBA_LEG = (0.6, 0.6, 0.62, 1.0)
_RGBA_FOOT = (0.1, 0.1, 0.1, 1.0)
_RGBA_FLOOR = (0.45, 0.5, 0.55, 1.0)


def _signs(leg: str) -> tuple[float, float]:
    """(sx, sy): +1 for front / left legs, -1 for rear / right legs."""
    return (1.0 if leg[0] == "F" else -1.0), (1.0 if leg[1] == "L" else -1.0)


def _collider(body, name: str | None = None, friction=BODY_FRICTION, **kwargs):
    return body.add(
        "geom",
        name=name,
        contype=ROBOT_CONTYPE,
        conaffinity=ROBOT_CONAFFINITY,
        condim=3,
        friction=friction,
        **kwargs,
    )


def _add_leg(trunk, leg: str, leg_index: int) -> None:
    sx, sy = _signs(leg)
    ranges = C.JOINT_RANGES[3 * leg_index : 3 * leg_index + 3]
    joint_kw = dict(
        type="hinge",
        limited=True,
        armature=C.JOINT_ARMATURE,
        frictionloss=C.JOINT_FRICTIONLOSS,
        damping=C.JOINT_DAMPING,
        # Stiff joint limits (time constant 2 * dt, impedance near 1): a joint-limit scale,
        # a locked joint included, must hold physically while the policy pushes against it.
        solreflimit=JOINT_LIMIT_SOLREF,
        solimplimit=JOINT_LIMIT_SOLIMP,
    )

    hx, hy, hz = C.HIP_POS
    hip = trunk.add("body", name=f"{leg}_hip", pos=(sx * hx, sy * hy, hz))
    ix, iy, iz = C.HIP_INERTIAL_POS
    # Hip CoM x points towards the trunk centre (front -, rear +), y outwards.
    hip.add("inertial", pos=(sx * ix, sy * iy, iz), mass=C.HIP_MASS, diaginertia=C.HIP_INERTIA)
    hip.add("joint", name=f"{leg}_hip", axis=(1, 0, 0), range=ranges[0], **joint_kw)
    _collider(
        hip,
        name=f"{leg}_hip_geom",
        type="cylinder",
        size=(0.046, 0.02),
        pos=(0.0, sy * 0.08, 0.0),
        quat=_QUAT_Y_TO_Z,
        rgba=_RGBA_LEG,
    )

    tx, ty, tz = C.THIGH_POS
    thigh = hip.add("body", name=f"{leg}_thigh", pos=(tx, sy * ty, tz))
    ix, iy, iz = C.THIGH_INERTIAL_POS
    thigh.add("inertial", pos=(ix, sy * iy, iz), mass=C.THIGH_MASS, diaginertia=C.THIGH_INERTIA)
    thigh.add("joint", name=f"{leg}_thigh", axis=(0, 1, 0), range=ranges[1], **joint_kw)
    _collider(
        thigh,
        name=f"{leg}_thigh_geom",
        type="box",
        size=(0.1065, 0.01225, 0.017),
        pos=(0.0, 0.0, -0.1065),
        quat=_QUAT_X_TO_Z,
        rgba=_RGBA_LEG,
    )

    calf = thigh.add("body", name=f"{leg}_calf", pos=C.CALF_POS)
    ix, iy, iz = C.CALF_INERTIAL_POS
    calf.add("inertial", pos=(ix, sy * iy, iz), mass=C.CALF_MASS, diaginertia=C.CALF_INERTIA)
    calf.add("joint", name=f"{leg}_calf", axis=(0, 1, 0), range=ranges[2], **joint_kw)
    calf.add(  # visual only
        "geom",
        name=f"{leg}_calf_geom",
        type="cylinder",
        size=(0.013, 0.06),
        pos=(0.01, 0.0, -0.06),
        contype=0,
        conaffinity=0,
        rgba=_RGBA_LEG,
    )
    _collider(
        calf,
        name=f"{leg}_foot",
        friction=FOOT_FRICTION,
        type="sphere",
        size=(C.FOOT_RADIUS,),
        pos=C.FOOT_POS,
        rgba=_RGBA_FOOT,
    )


def build_mjcf(kp: float = C.KP, kd: float = C.KD, keyframe: bool = True) -> mjcf.RootElement:
    """Assemble the Go2 on a floor as an ``mjcf.RootElement`` (PD gains ``kp``, ``kd``).

    ``keyframe`` adds the ``home`` key (19 qpos + 12 ctrl); pass False before attaching
    anything that adds degrees of freedom (a key's qpos must match the model's nq).
    """
    root = mjcf.RootElement(model="go2")
    root.compiler.angle = "radian"
    root.option.timestep = C.SIM_DT
    root.option.integrator = "implicitfast"
    root.option.solver = "Newton"
    root.option.cone = "pyramidal"
    root.option.iterations = SOLVER_ITERATIONS
    root.option.ls_iterations = SOLVER_LS_ITERATIONS
    root.option.flag.island = "disable"

    wb = root.worldbody
    wb.add("light", name="sun", type="directional", pos=(0, 0, 3), dir=(0, 0, -1))
    # A 0.5 m checker (visual only) so that motion reads in rendered videos.
    grid = root.asset.add(
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        width=64,
        height=64,
        rgb1=_RGBA_FLOOR[:3],
        rgb2=tuple(0.8 * c for c in _RGBA_FLOOR[:3]),
    )
    grid_material = root.asset.add(
        "material", name="grid", texture=grid, texrepeat=(1, 1), texuniform=True
    )
    floor = wb.add(
        "geom",
        name="floor",
        type="plane",
        size=(0, 0, 0.05),
        friction=FLOOR_FRICTION,
        contype=FLOOR_CONTYPE,
        conaffinity=FLOOR_CONAFFINITY,
        condim=3,
        priority=1,
        material=grid_material,
    )

    trunk = wb.add("body", name="trunk", pos=(0.0, 0.0, C.STANDING_HEIGHT))
    trunk.add("freejoint", name=FREE_JOINT_NAME)
    trunk.add("inertial", pos=C.TRUNK_INERTIAL_POS, mass=C.TRUNK_MASS, diaginertia=C.TRUNK_INERTIA)
    _collider(trunk, name="trunk_geom", type="box", size=C.TRUNK_HALF_SIZE, rgba=_RGBA_TRUNK)
    _collider(
        trunk,
        name="head_cylinder",
        type="cylinder",
        size=(0.05, 0.045),
        pos=(0.285, 0.0, 0.01),
        quat=_QUAT_Y_TO_Z,
        rgba=_RGBA_TRUNK,
    )
    _collider(
        trunk,
        name="head_sphere",
        type="sphere",
        size=(0.047,),
        pos=(0.293, 0.0, -0.06),
        rgba=_RGBA_TRUNK,
    )
    trunk.add("site", name="imu", pos=C.IMU_POS, size=(0.01,))
    trunk.add("site", name="payload", pos=C.PAYLOAD_POS, size=(0.01,))

    for i, leg in enumerate(C.LEG_NAMES):
        _add_leg(trunk, leg, i)

    for name, (lo, hi), tau in zip(C.JOINT_NAMES, C.JOINT_RANGES, C.TORQUE_LIMITS, strict=True):
        root.actuator.add(
            "general",
            name=name,
            joint=name,
            gaintype="fixed",
            biastype="affine",
            gainprm=(kp,),
            biasprm=(0.0, -kp, -kd),
            ctrllimited=True,
            ctrlrange=(lo, hi),
            forcelimited=True,
            forcerange=(-tau, tau),
        )

    for name in C.JOINT_NAMES:
        root.sensor.add("actuatorfrc", name=f"{name}_torque", actuator=name)
    for leg in C.LEG_NAMES:
        root.sensor.add(
            "contact",
            name=f"{leg}_foot_contact",
            geom1=floor,
            geom2=f"{leg}_foot",
            num=1,
            data=FOOT_CONTACT_DATA,
            reduce="netforce",
        )
    for body in termination_bodies():
        root.sensor.add(
            "contact", name=f"{body}_contact", body1=body, geom2=floor, num=1, data="found"
        )

    if keyframe:
        root.keyframe.add("key", name="home", qpos=home_qpos(), ctrl=C.HOME_POSE)
    return root


def termination_bodies() -> tuple[str, ...]:
    """Bodies whose floor contact ends an episode: trunk, then each leg's hip and thigh."""
    return ("trunk",) + tuple(f"{leg}_{part}" for leg in C.LEG_NAMES for part in ("hip", "thigh"))


def build_model(kp: float = C.KP, kd: float = C.KD, keyframe: bool = True) -> mujoco.MjModel:
    """Compile :func:`build_mjcf` into a ``mujoco.MjModel``."""
    root = build_mjcf(kp=kp, kd=kd, keyframe=keyframe)
    return mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())


def home_qpos() -> np.ndarray:
    """Standing state (19,): trunk at STANDING_HEIGHT, upright, joints at HOME_POSE."""
    return np.array((0.0, 0.0, C.STANDING_HEIGHT, 1.0, 0.0, 0.0, 0.0) + C.HOME_POSE)


def reset_to_home(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Put ``data`` in the standing state with ctrl = HOME_POSE and run mj_forward."""
    mujoco.mj_resetData(model, data)
    data.qpos[:19] = home_qpos()
    data.ctrl[: C.NUM_JOINTS] = C.HOME_POSE
    mujoco.mj_forward(model, data)


def sensor_slice(model: mujoco.MjModel, name: str) -> slice:
    """The ``data.sensordata`` slice of the sensor called ``name``."""
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
    if sid < 0:
        raise KeyError(f"no sensor named {name!r}")
    adr = int(model.sensor_adr[sid])
    return slice(adr, adr + int(model.sensor_dim[sid]))


def attach_payload(
    root: mjcf.RootElement,
    mass: float,
    size: tuple[float, float, float] = (0.05, 0.05, 0.02),
    name: str = "box",
) -> mjcf.Element:
    """Weld a box payload (half-sizes ``size``, ``mass`` kg) on the trunk's ``payload`` site.

    The box sits on top of the site (its bottom face on the trunk's top). It is a separate
    body attached through ``mjcf`` (its names get the prefix ``"{name}/"``), adds no degrees
    of freedom and does not collide. Returns the attachment frame. For the randomised
    trunk-mass offset prefer editing ``model.body_mass`` of ``trunk`` in the compiled model
    (the model structure then stays identical across environments).
    """
    payload = mjcf.RootElement(model=name)
    body = payload.worldbody.add("body", name="payload_body", pos=(0.0, 0.0, size[2]))
    body.add(
        "geom",
        name="payload_geom",
        type="box",
        size=size,
        mass=mass,
        contype=0,
        conaffinity=0,
        rgba=(0.8, 0.4, 0.1, 1.0),
    )
    return root.find("site", "payload").attach(payload)
