import pytest

from embodyrl.eval.plots import plot_learning_curves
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
