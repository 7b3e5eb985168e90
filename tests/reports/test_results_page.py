"""docs/results.md is generated: the committed page is what the committed result files give,
and it shows the identification experiment's tables and plots from their folder."""

from pathlib import Path

import pytest

from embodyrl.reports.results_page import results_page

ROOT = Path(__file__).resolve().parents[2]


def test_the_committed_results_page_is_the_rendering_of_the_committed_result_files():
    page = "\n".join(results_page(ROOT / "artifacts"))
    assert page == (ROOT / "docs" / "results.md").read_text(), (
        "docs/results.md is stale: run python recipes/render_results.py"
    )


def test_table_i_and_the_window_sweep_come_from_the_identification_folder():
    page = results_page(ROOT / "artifacts")
    assert "## Encoders on the same data and budget (the paper's Table I)" in page
    assert "## History length T" in page
    for stem in ("encoders", "windows"):
        image = f"![{stem}](../artifacts/paper_eval/identification/{stem}.png)"
        assert image in page
        assert (ROOT / "artifacts/paper_eval/identification" / f"{stem}.png").is_file()


def test_a_probe_of_shipped_weights_is_named_after_the_model_not_its_old_path():
    """The identifiability probe ran on the base policy's training checkpoint, at a path that
    no longer exists; the page names it by the weights' md5, which the shipped file records."""
    page = "\n".join(results_page(ROOT / "artifacts"))
    section = page.split("## What one step of the policy's own state already names")[1]
    protocol = next(line for line in section.splitlines() if line.startswith("Protocol:"))
    assert protocol.startswith("Protocol: the shipped `base_policy` (md5 81289092a9be)")
    assert "ppo_urma_embodiment" not in protocol


def test_the_gait_section_says_what_its_figure_shows():
    page = "\n".join(results_page(ROOT / "artifacts"))
    section = page.split("## Foot-contact timelines")[1].split("\n## ")[0]
    assert "1 trial per (condition, model)" in section
    assert "No Adaptation and Explicit on `nominal_forward`, `fr_leg_0.3`" in section
    assert "\n\n\n" not in section


def test_render_results_writes_nothing_when_the_readme_lacks_its_markers(tmp_path):
    import shutil

    from recipes.render_results import main as render

    artifacts = tmp_path / "artifacts"
    shutil.copytree(ROOT / "artifacts", artifacts)
    cards = {p: p.read_bytes() for p in artifacts.glob("*/MODEL_CARD.md")}
    for path in cards:
        path.write_text("stale")
    (tmp_path / "README.md").write_text("# no generated sections here\n")
    doc = tmp_path / "results.md"
    args = [
        "--artifacts",
        str(artifacts),
        "--doc",
        str(doc),
        "--readme",
        str(tmp_path / "README.md"),
    ]
    with pytest.raises(ValueError, match=r"README.md has no .* section for \['headline'\]"):
        render(args)
    assert not doc.exists() and all(p.read_text() == "stale" for p in cards)
    (tmp_path / "README.md").write_text(
        "<!-- BEGIN GENERATED: headline -->\n<!-- END GENERATED: headline -->\n"
    )
    render(args)  # with the markers: every card, the page and the headline
    assert all(p.read_bytes() == text for p, text in cards.items())
    assert doc.read_text() == (ROOT / "docs" / "results.md").read_text()
