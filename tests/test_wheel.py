"""The package installs like one: build the wheel, install it into a fresh venv outside the
repository (reusing this venv's dependencies, nothing downloaded), and there run the smoke
training, an evaluation of a zoo model and the adapter composition from package data alone.

Slow (it builds a wheel and runs three small jobs in a new interpreter): ``-m "not slow"``
skips it."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    import embodyrl
    from embodyrl import zoo
    from embodyrl.paths import config_dir
    from embodyrl.training.pipeline import hydra_compose
    from embodyrl.training.ppo import PPOTrainer
    from embodyrl.eval.conditions import evaluate_conditions
    from embodyrl.eval.estimates import load_adaptive_probe

    here = Path(embodyrl.__file__).resolve()
    assert Path(sys.argv[1]).resolve() in here.parents, here  # the wheel, not the checkout
    assert config_dir() == here.parent / "configs", config_dir()
    cfg = hydra_compose("ppo_urma", ["preset=smoke", "logging.wandb_mode=disabled", "threads=1",
                                     "max_minutes=null"])
    trainer = PPOTrainer(cfg, Path("smoke_run"))
    trainer.train()
    assert trainer.counters["frames"] == 192
    policy, state = zoo.load_policy("base_policy")
    env_cfg = state["config"]["env"]
    adaptive, _ = load_adaptive_probe(zoo.model_path("base_policy"),
                                      zoo.model_path("adapter_explicit"), env_cfg)
    results = evaluate_conditions(policy, ["fr_leg_0.1"], trials=2, seed=0, env_cfg=env_cfg,
                                  num_steps=20, descriptions=["true", "adaptive"],
                                  adaptive=adaptive)
    assert set(results["fr_leg_0.1"]) == {"true", "adaptive"}
    print("wheel ok", sorted(results["fr_leg_0.1"]))
    """
)


def _packages(root: Path) -> set[str]:
    return {
        ".".join(p.parent.relative_to(root).parts) for p in (root / "embodyrl").rglob("__init__.py")
    }


@pytest.mark.slow
def test_the_wheel_installs_and_runs_outside_the_repository(tmp_path):
    build = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp_path / "dist"), str(ROOT)],
        capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert build.returncode == 0, build.stderr[-3000:]
    (wheel,) = (tmp_path / "dist").glob("embodyrl-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    shipped = {n.rsplit("/", 1)[0].replace("/", ".") for n in names if n.endswith("__init__.py")}
    assert _packages(ROOT) <= shipped, "a subpackage is missing from pyproject's packages"
    for data in (
        "configs/ppo_urma.yaml",
        "configs/preset/smoke.yaml",
        "configs/conditions/base_policy.yaml",
        "configs/pipeline/base_policy.yaml",
    ):
        assert f"embodyrl/{data}" in names, data  # fmt: skip
    assert any(n.endswith("LICENSE") for n in names)

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    purelib = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    site = subprocess.run([str(python), "-c", purelib], capture_output=True, text=True,
                          check=True).stdout.strip()  # fmt: skip
    # This venv's dependencies by path (its .pth files, the editable checkout among them, are
    # not processed from a path entry, so `embodyrl` can only come from the wheel).
    Path(site, "_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "-q", "--target",
         site, str(wheel)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert install.returncode == 0, install.stderr[-3000:]
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "EMBODYRL_ARTIFACTS": str(ROOT / "artifacts"), "PYTHONPATH": ""}
    out = subprocess.run([str(python), "-c", SCRIPT, str(site)], cwd=work, env=env,
                         capture_output=True, text=True, timeout=900)  # fmt: skip
    assert out.returncode == 0, out.stderr[-3000:]
    assert "wheel ok" in out.stdout
