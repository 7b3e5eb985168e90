import pytest

from embodyrl.eval import plots
from embodyrl.eval.descriptions import NOMINAL
from embodyrl.eval.periodic import BASELINE, PROBE_SEGMENTS
from embodyrl.eval.plots import (
    eval_conditions,
    plot_eval_curves,
    plot_learning_curves,
    read_metrics_csv,
)
from embodyrl.logging import RunLogger


def make_csv(run_dir):
    with RunLogger(run_dir, wandb_mode="disabled") as logger:
        for it in range(10):
            logger.log(
                {
                    "frames": 1000 * (it + 1),
                    "wall_clock_s": 0.5 * it,
                    "train/episode_return": float(it) ** 0.5,
                    "reward_terms/tracking_xy": 0.1 * it,
                },
                step=it,
            )
            if it % 3 == 0:  # logged on its own: no frames/wall_clock_s in this row
                logger.log({"eval/episode_return": float(it)}, step=it)
    return logger.csv_path


def test_plot_written(tmp_path):
    csv_path = make_csv(tmp_path)
    out = plot_learning_curves(csv_path, tmp_path / "plots" / "curves.png", title="run")
    assert out == tmp_path / "plots" / "curves.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 1000


def test_missing_keys_skipped_with_warning(tmp_path):
    csv_path = make_csv(tmp_path)
    with pytest.warns(UserWarning, match="not_logged"):
        out = plot_learning_curves(
            csv_path, tmp_path / "c.png", y_keys=("eval/episode_return", "not_logged")
        )
    assert out.stat().st_size > 0


def test_no_known_keys_raises(tmp_path):
    csv_path = make_csv(tmp_path)
    with pytest.raises(ValueError, match="none of the y keys"):
        plot_learning_curves(csv_path, tmp_path / "c.png", y_keys=("a", "b"))
    with pytest.raises(ValueError, match="none of the x keys"):
        plot_learning_curves(csv_path, tmp_path / "c.png", x_keys=("time",))


def test_empty_csv_raises(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(ValueError, match="empty"):
        plot_learning_curves(empty, tmp_path / "c.png")
    header_only = tmp_path / "metrics.csv"
    header_only.write_text("step,frames,train/episode_return\n")
    with pytest.raises(ValueError, match="empty"):
        plot_learning_curves(header_only, tmp_path / "c.png")
    with pytest.raises(FileNotFoundError):
        plot_learning_curves(tmp_path / "missing.csv", tmp_path / "c.png")


def write_eval_csv(path, conditions=("fr_leg_0.3", "payload_5kg"), no_adaptation=True):
    """A periodic-evaluation metrics.csv as the trainer writes it: a training row per step
    and, every other step, an evaluation row without frames."""
    metrics = ("survival", "return", "distance_m", "joint_speed_max")
    prefixes = ["eval/", *(f"eval/{c}/" for c in conditions)]
    if no_adaptation:
        prefixes += [p + "no_adaptation/" for p in prefixes]
    eval_cols = [p + m for p in prefixes for m in metrics]
    lines = [",".join(["step", "frames", "train/episode_return", *eval_cols])]
    for it in range(6):
        lines.append(f"{it},{1000 * (it + 1)},{it}" + "," * len(eval_cols))
        if it % 2 == 0:
            lines.append(f"{it},,," + ",".join(str(0.1 * it + j) for j in range(len(eval_cols))))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_eval_curves_per_condition(tmp_path):
    csv_path = write_eval_csv(tmp_path / "metrics.csv")
    assert (BASELINE, PROBE_SEGMENTS[NOMINAL]) == (plots.BASELINE, plots.NO_ADAPTATION + "/")
    conditions = eval_conditions(read_metrics_csv(csv_path))
    assert list(conditions) == ["nominal", "fr_leg_0.3", "payload_5kg"]
    assert (
        conditions["fr_leg_0.3"]["no_adaptation"]["return"]
        == "eval/fr_leg_0.3/no_adaptation/return"
    )
    assert conditions["nominal"]["oracle"]["survival"] == "eval/survival"
    out = plot_eval_curves(csv_path, tmp_path / "plots" / "eval_curves.png", title="run")
    assert out == tmp_path / "plots" / "eval_curves.png"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 1000
    oracle_only = write_eval_csv(tmp_path / "oracle.csv", no_adaptation=False)
    assert plot_eval_curves(oracle_only, tmp_path / "oracle.png").is_file()


def test_no_eval_curves_without_condition_columns(tmp_path):
    baseline_only = write_eval_csv(tmp_path / "baseline.csv", conditions=())
    assert plot_eval_curves(baseline_only, tmp_path / "a.png") is None
    assert plot_eval_curves(make_csv(tmp_path), tmp_path / "b.png") is None
    assert not (tmp_path / "a.png").exists() and not (tmp_path / "b.png").exists()


def _axes():
    from embodyrl.eval.plots import figure_grid

    return figure_grid(1, 1)[1][0][0]


def test_axes_carry_units_fixed_ranges_and_reference_lines():
    import numpy as np

    from embodyrl.eval.plots import style_axis

    ax = _axes()
    style_axis(ax, "eval/fr_leg_0.3/survival", np.array([0.98, 0.99]))
    assert ax.get_ylabel() == "survival (fraction of trials)" and ax.get_ylim() == (0.0, 1.05)
    ax = _axes()
    style_axis(ax, "eval/joint_speed_max", np.array([9.0, 10.0]))
    assert [line.get_ydata()[0] for line in ax.get_lines()] == [15.0]
    assert ax.get_ylabel() == "max joint speed (rad/s)"
    ax = _axes()
    style_axis(ax, "val/rmse_all_norm", np.array([0.5]))
    assert [line.get_ydata()[0] for line in ax.get_lines()] == [1.0]


def test_a_free_axis_never_zooms_into_noise():
    import numpy as np

    from embodyrl.eval.plots import style_axis

    ax = _axes()
    ax.plot([0, 1], [0.9, 0.905])
    style_axis(ax, "train/something", np.array([0.9, 0.905]))
    low, high = ax.get_ylim()
    assert high - low == pytest.approx(0.1 * 0.905)  # 10 % of the magnitude, not 0.005
    assert low < 0.9 and high > 0.905


def test_lineage_curves_mark_every_stage_boundary(tmp_path):
    csv_path = tmp_path / "lineage.csv"
    rows = ["stage_index,lineage_frames,train/episode_return"]
    rows += [f"{i // 4},{100 * i},{i}" for i in range(12)]  # stages 0, 1, 2
    csv_path.write_text("\n".join(rows) + "\n")
    from embodyrl.eval import plots as p

    marked = []
    original = p._mark_stages

    def spy(ax, x, stage):
        original(ax, x, stage)
        marked.append([line.get_xdata()[0] for line in ax.get_lines() if line.get_ls() == "--"])

    p._mark_stages = spy
    try:
        plot_learning_curves(csv_path, tmp_path / "c.png", ("train/episode_return",),
                             ("lineage_frames",))  # fmt: skip
    finally:
        p._mark_stages = original
    assert marked == [[400.0, 800.0]]
