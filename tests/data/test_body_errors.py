"""body_errors: an adapter's width and mass errors split by body, on a collected dataset."""

import json
import re
from types import SimpleNamespace

import pytest
import torch

from embodyrl.data.body_errors import REACHING_SCALE, body_errors
from embodyrl.data.dataset import EmbodimentDataset
from embodyrl.envs.description import JOINT_COLUMNS
from embodyrl.modules.adaptive_policy import canonical_joint_description
from embodyrl.reports.adapter_sweep import body_columns, body_lines
from tests.data.conftest import ROOT

COLUMNS = ("nominal", "torque_limit", "range_min", "range_max")


class ZeroAdapter(torch.nn.Module):
    """Predicts zeros: every error is minus the truth, which the dataset's grid gives."""

    def __init__(self, representation="explicit"):
        super().__init__()
        self.cfg = SimpleNamespace(representation=representation, columns=COLUMNS, window=4)

    def forward(self, history, mask):
        return torch.zeros(history.shape[0], 12, len(COLUMNS)), torch.zeros(history.shape[0], 1)


def canonical_leg_width() -> float:
    d = canonical_joint_description()
    width = d[:, JOINT_COLUMNS.index("range_max")] - d[:, JOINT_COLUMNS.index("range_min")]
    legs = width.reshape(4, 3).mean(-1)
    assert torch.allclose(legs, legs[0])  # the Go2's four legs have the same ranges
    return float(legs[0])


def test_errors_by_scale_mass_and_class_are_minus_the_truth_for_a_zero_predictor(tiny_dataset):
    data = EmbodimentDataset(tiny_dataset, "train")
    out = body_errors(ZeroAdapter(), data, reaching_scale=0.0, stride=1)
    width = canonical_leg_width()
    # the tiny grid: scale-major, so 0.0 (a lock) then 0.1, each over the mass offsets
    assert set(out["by_scale"]) == {"0.0", "0.1"}
    for scale, row in out["by_scale"].items():
        assert row["width"]["bias"] == pytest.approx(-float(scale) * width, abs=1e-4)
        assert row["width"]["noise"] == pytest.approx(0.0, abs=1e-5)  # the body never changes
    for offset, row in out["by_mass_offset"].items():
        assert row["mass"]["bias"] == pytest.approx(-float(offset), abs=1e-4)
        assert row["mass"]["rmse"] == pytest.approx(abs(float(offset)), abs=1e-4)
    assert set(out["by_class"]) == {"reaching", "unreached"}  # 0.0 reaches, 0.1 is above it
    assert out["by_class"]["reaching"] == out["by_scale"]["0.0"]
    total = sum(r["width"]["windows"] for r in out["by_scale"].values())
    assert total == len(data)


def test_a_stride_keeps_every_kth_window(tiny_dataset):
    data = EmbodimentDataset(tiny_dataset, "train")
    out = body_errors(ZeroAdapter(), data, reaching_scale=0.2, stride=4)
    windows = sum(r["width"]["windows"] for r in out["by_class"].values())
    assert windows == len(data.rows[::4])


def test_a_latent_adapter_or_a_bad_reaching_scale_is_refused(tiny_dataset):
    data = EmbodimentDataset(tiny_dataset, "train")
    with pytest.raises(ValueError, match="needs an explicit adapter"):
        body_errors(ZeroAdapter("latent"), data, reaching_scale=0.2)
    with pytest.raises(ValueError, match=r"reaching_scale=1.0: need 0 <= value < 1"):
        body_errors(ZeroAdapter(), data, reaching_scale=1.0)


def test_the_table_columns_pool_the_mass_rmse_over_classes_by_their_windows():
    def cls(width_rmse, mass_rmse, windows):
        return {"width": {"rmse": width_rmse, "bias": 0.1, "windows": windows},
                "mass": {"rmse": mass_rmse, "windows": windows}}  # fmt: skip

    errors = {"by_class": {"reaching": cls(0.3, 1.0, 1), "intact": cls(0.1, 2.0, 3)}}
    row = body_columns(errors)
    assert row["width_rmse_reaching"] == 0.3 and row["width_bias_reaching"] == 0.1
    assert row["width_rmse_unreached"] is None  # no such bodies
    assert row["mass_rmse_kg"] == pytest.approx(((1.0 + 3 * 4.0) / 4) ** 0.5)
    assert body_columns(None) == dict.fromkeys(row)  # a latent variant: empty columns


def test_the_results_page_table_has_a_row_per_explicit_variant_and_none_for_latent_ones():
    body = {
        "width": {"rmse": 0.3, "bias": -0.25, "windows": 2},
        "mass": {"rmse": 0.8, "windows": 2},
    }
    variants = {"lstm": {"body_errors": {"by_class": {"reaching": body}}}, "latent": {}}
    lines = body_lines(variants)
    rows = [line for line in lines if line.startswith("| lstm")]
    assert rows == ["| lstm | 0.300 | -0.250 | - | - | 0.800 |"]
    assert not any(line.startswith("| latent") for line in lines)
    assert body_lines({"latent": {"body_errors": None}}) == []  # no explicit variant: no table


def test_the_reaching_scale_is_the_probes_largest_identifiable_fr_scale():
    rows = json.loads((ROOT / "artifacts/paper_eval/identifiability.json").read_text())["rows"]
    told = {float(k.split("_")[-1]): r["cells"]["q, qdot, prev action / T=20"]["accuracy"]
            for k, r in rows.items() if re.fullmatch(r"fr_leg_[0-9.]+", k)}  # fmt: skip
    identifiable = [scale for scale, accuracy in told.items() if accuracy > 0.75]
    assert max(identifiable) == REACHING_SCALE
    assert all(told[s] < 0.6 for s in told if s > REACHING_SCALE)
