"""docs/results.md is generated: the committed page is what the committed result files give,
and it shows the identification experiment's tables and plots from their folder."""

from pathlib import Path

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
