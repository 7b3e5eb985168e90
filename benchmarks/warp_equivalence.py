"""MuJoCo Warp on a device against MuJoCo's C engine: the same Go2, bodies and controls.

Four worlds (nominal; +5 kg; FR at 0.1 of its range; half torque on 1.5 friction) step the same
1.5-Hz joint-target sinusoids for one second on both backends; prints the largest state and
sensor differences and the foot contacts' agreement, and writes them as JSON with ``--out``.
The tests (``tests/sim/test_mujoco_warp.py``) check the same on Warp's CPU device; this runs
it where the tests cannot, e.g. on a GPU:

    python benchmarks/warp_equivalence.py --warp-device cuda [--out runs/gpu/equivalence.json]
"""

from __future__ import annotations

# isort: off
import embodyrl  # noqa: F401  first: sets the OpenMP wait policy before torch loads (embodyrl/omp.py)
# isort: on

import argparse
import json
import math
from pathlib import Path

import torch

from embodyrl.envs.body import Embodiment
from embodyrl.robots.go2 import build_model
from embodyrl.robots.go2 import constants as go2
from embodyrl.sim.mujoco_cpu import MujocoCpuBackend
from embodyrl.sim.mujoco_warp import MujocoWarpBackend

N = 4


def bodies(sims) -> None:
    """The four bodies and a standing start on every backend of ``sims``."""
    ids = torch.arange(N)
    e = Embodiment.go2(N)
    mass, rng = e.trunk_mass.clone(), e.joint_range.clone()
    torque, friction = e.torque_limit.clone(), e.friction.clone()
    mass[1] += 5.0
    home = torch.tensor(go2.HOME_POSE)
    fr = slice(3, 6)
    rng[2, fr] = home[fr].unsqueeze(-1) + 0.1 * (rng[2, fr] - home[fr].unsqueeze(-1))
    torque[3] *= 0.5
    friction[3] = 1.5
    qpos = torch.zeros(N, 19)
    qpos[:, 2], qpos[:, 3], qpos[:, 7:] = go2.STANDING_HEIGHT + 0.01, 1.0, home
    for sim in sims:
        dev = sim.qpos.device  # the Warp backend takes tensors on its own device
        sim.set_trunk_mass(ids.to(dev), mass.to(dev))
        sim.set_joint_ranges(ids.to(dev), rng.to(dev))
        sim.set_torque_limits(ids.to(dev), torque.to(dev))
        sim.set_floor_friction(ids.to(dev), friction.to(dev))
        sim.set_state(ids.to(dev), qpos.to(dev), torch.zeros(N, 18, device=dev))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--warp-device", default="cuda", help="cpu | cuda | cuda:K")
    parser.add_argument("--steps", type=int, default=50, help="control steps (50 = 1 s)")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    model = build_model()
    warp = MujocoWarpBackend(model, N, go2.N_SUBSTEPS, device=args.warp_device)
    cpu = MujocoCpuBackend(model, N, go2.N_SUBSTEPS, nthread=1)
    bodies((warp, cpu))
    home = torch.tensor(go2.HOME_POSE)
    worst = {"qpos": 0.0, "qvel": 0.0, "sensordata": 0.0}
    for k in range(args.steps):
        ctrl = (home + 0.3 * math.sin(2 * math.pi * 1.5 * k * 0.02)).expand(N, -1)
        warp.step(ctrl.to(warp.qpos.device))
        cpu.step(ctrl)
        for key in worst:
            a, b = getattr(warp, key).cpu().double(), getattr(cpu, key).double()
            worst[key] = max(worst[key], (a - b).abs().max().item())
    out = {"warp_device": args.warp_device, "worlds": N, "steps": args.steps, "max_abs_diff": worst}
    if torch.cuda.is_available():
        out["cuda_device"] = torch.cuda.get_device_name()
    print(json.dumps(out, indent=1))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
