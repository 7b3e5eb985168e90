"""The commit a run records: ``-dirty`` exactly when the code that ran differs from it."""

import subprocess

import pytest

from embodyrl.provenance import git_commit


def _git(repo, *args):
    subprocess.run(
        ["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
        cwd=repo,
        check=True,
        capture_output=True,
    )


@pytest.fixture
def repo(tmp_path, monkeypatch):
    _git(tmp_path, "init", "-q")
    (tmp_path / "embodyrl").mkdir()
    (tmp_path / "embodyrl" / "core.py").write_text("x = 1\n")
    (tmp_path / "README.md").write_text("readme\n")
    _git(tmp_path, "add", ".")
    _git(tmp_path, "commit", "-q", "-m", "first")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _head(repo):
    return subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, check=True
    ).stdout.strip()


def test_a_clean_tree_records_the_bare_commit(repo):
    assert git_commit() == _head(repo)


def test_an_untracked_artifact_or_note_leaves_the_tree_clean(repo):
    (repo / "artifacts" / "new_policy").mkdir(parents=True)
    (repo / "artifacts" / "new_policy" / "policy.pt").write_bytes(b"weights")
    (repo / "notes.txt").write_text("a note\n")
    assert git_commit() == _head(repo)


def test_a_changed_tracked_file_anywhere_is_dirty(repo):
    (repo / "README.md").write_text("changed\n")
    assert git_commit() == _head(repo) + "-dirty"


@pytest.mark.parametrize("folder", ["embodyrl", "recipes", "configs"])
def test_an_untracked_file_among_the_code_is_dirty_from_any_folder(repo, folder, monkeypatch):
    (repo / folder).mkdir(exist_ok=True)
    (repo / folder / "new.py").write_text("y = 2\n")
    monkeypatch.chdir(repo / "embodyrl")
    assert git_commit() == _head(repo) + "-dirty"


def test_outside_a_repository_the_commit_is_unknown(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))
    assert git_commit() == "unknown"
