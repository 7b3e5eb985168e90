import csv
import socket

import numpy as np
import pytest
import torch

from embodyrl.logging import RunLogger


@pytest.fixture(autouse=True)
def _no_network(monkeypatch):
    """Offline W&B must not reach the network: any non-local connect from Python fails."""
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.setenv("WANDB_BASE_URL", "http://127.0.0.1:9")  # nothing listens there
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    monkeypatch.delenv("WANDB_MODE", raising=False)
    real_connect = socket.socket.connect

    def connect(self, address):
        if self.family in (socket.AF_INET, socket.AF_INET6):
            host = address[0]
            if host not in ("127.0.0.1", "::1", "localhost"):
                raise AssertionError(f"network access attempted: {address}")
        return real_connect(self, address)

    monkeypatch.setattr(socket.socket, "connect", connect)


@pytest.fixture(scope="module", autouse=True)
def _wandb_teardown():
    yield
    import wandb

    wandb.teardown()  # stop the wandb-core service this module started


def read_csv(path):
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        return reader.fieldnames, list(reader)


def test_csv_rows_and_widened_header(tmp_path):
    with RunLogger(tmp_path, {"lr": 1e-3}, wandb_mode="disabled") as logger:
        logger.log({"a": 1.0, "b": torch.tensor(2.5)}, step=0)
        logger.log({"a": torch.tensor([3.0])}, step=1)
        header, rows = read_csv(logger.csv_path)  # readable while the run is going
        assert header == ["step", "a", "b"]
        assert len(rows) == 2
        logger.log({"a": 4.0, ("reward_terms", "tracking_xy"): 0.5}, step=2)
    header, rows = read_csv(tmp_path / "metrics.csv")
    assert header == ["step", "a", "b", "reward_terms/tracking_xy"]
    assert [r["step"] for r in rows] == ["0", "1", "2"]
    assert float(rows[0]["b"]) == 2.5 and rows[0]["reward_terms/tracking_xy"] == ""
    assert rows[1]["b"] == ""
    assert float(rows[2]["reward_terms/tracking_xy"]) == 0.5
    assert "lr" in (tmp_path / "config.yaml").read_text()


def test_log_rejects_bad_values(tmp_path):
    with RunLogger(tmp_path, wandb_mode="disabled") as logger:
        with pytest.raises(ValueError, match="scalar"):
            logger.log({"x": torch.zeros(3)}, step=0)
        with pytest.raises(ValueError, match="reserved"):
            logger.log({"step": 1}, step=0)
    with pytest.raises(RuntimeError, match="closed"):
        logger.log({"x": 1.0}, step=1)


def test_resume_appends_and_truncates(tmp_path):
    with RunLogger(tmp_path, wandb_mode="disabled") as logger:
        for s in range(5):
            logger.log({"loss": float(s)}, step=s * 10)
    with RunLogger(tmp_path, wandb_mode="disabled", resume=True) as logger:
        assert logger.truncate_after(20) == 3  # steps 20, 30, 40 are dropped
        logger.log({"loss": 2.5, "new": 1.0}, step=20)
    header, rows = read_csv(tmp_path / "metrics.csv")
    assert header == ["step", "loss", "new"]
    assert [r["step"] for r in rows] == ["0", "10", "20"]
    assert rows[-1]["loss"] == "2.5" and rows[0]["new"] == ""


def test_not_resuming_starts_a_new_csv(tmp_path):
    with RunLogger(tmp_path, wandb_mode="disabled") as logger:
        logger.log({"x": 1.0}, step=0)
    with (
        pytest.warns(UserWarning, match="resume=False"),
        RunLogger(tmp_path, wandb_mode="disabled"),
    ):
        pass
    assert read_csv(tmp_path / "metrics.csv") == (["step"], [])


def test_bad_wandb_mode(tmp_path):
    with pytest.raises(ValueError, match="'offlne'.*offline, online, disabled"):
        RunLogger(tmp_path, wandb_mode="offlne")


def test_offline_wandb_run_and_resume(tmp_path):
    import wandb

    logger = RunLogger(tmp_path, {"seed": 1}, run_name="t")
    assert logger.wandb_run is not None and logger.wandb_run.offline
    run_id = logger.wandb_id
    assert (tmp_path / "wandb_id.txt").read_text().strip() == run_id
    wandb_dir = logger.wandb_dir
    assert wandb_dir.parent == tmp_path / "wandb"
    assert wandb_dir.name.startswith("offline-run-") and wandb_dir.name.endswith(run_id)
    logger.log({"train/episode_return": torch.tensor(1.5)}, step=3)
    video = logger.log_video(np.zeros((4, 8, 8, 3), np.uint8), step=3, fps=10)
    assert video is not None and video.stat().st_size > 0
    logger.close()
    assert wandb.run is None
    assert list(wandb_dir.glob("*.wandb"))

    with RunLogger(tmp_path, resume=True) as resumed:
        assert resumed.wandb_id == run_id
        resumed.log({"train/episode_return": 2.0}, step=4)
    assert wandb.run is None
    _, rows = read_csv(tmp_path / "metrics.csv")
    assert [r["step"] for r in rows] == ["3", "4"]


def test_log_video_never_raises(tmp_path):
    with RunLogger(tmp_path, wandb_mode="disabled") as logger:
        with pytest.warns(UserWarning, match="could not write video"):
            assert logger.log_video(np.zeros((4, 8)), step=0) is None
        path = logger.log_video(np.random.rand(3, 6, 6, 3).astype(np.float32), step=7)
    assert path == tmp_path / "videos" / "eval_video_000000007.gif"
    assert path.read_bytes()[:3] == b"GIF"
