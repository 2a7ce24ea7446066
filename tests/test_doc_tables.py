"""Every deep-RL table printed in the README and docs/deep-rl.md is what its committed CSV gives
(paper_figures.doc_tables recomputes each block), so a number cannot drift from its data."""
from pathlib import Path

import pytest

from paper_figures import doc_tables

ROOT = Path(__file__).resolve().parent.parent
DOCS = ["README.md", "docs/deep-rl.md"]


@pytest.mark.parametrize("doc", DOCS)
def test_every_table_block_equals_its_csv(doc):
    text = (ROOT / doc).read_text()
    assert doc_tables.render(text, ROOT) == text, (
        f"{doc} has a stale table: python -m paper_figures.doc_tables --write {doc}")


def test_the_docs_print_every_committed_deep_csv():
    """Each deep CSV with evaluation or diversity rows is shown as a table somewhere."""
    shown = {m.group("spec").split()[1] for doc in DOCS
             for m in doc_tables.BLOCK.finditer((ROOT / doc).read_text())}
    deep = {f"docs/results/{p.name}" for p in (ROOT / "docs/results").glob("*.csv")
            if p.name.startswith(("pets_fig", "mbpo_fig", "pomp_fig", "train_sweep_",
                                  "exploration"))}
    assert deep <= shown, sorted(deep - shown)


def test_a_changed_number_is_caught():
    """Negative control: one digit changed in a table row makes the block stale."""
    text = (ROOT / "docs/deep-rl.md").read_text()
    m = next(doc_tables.BLOCK.finditer(text))
    body = m.group("body")
    row = body.splitlines()[2]
    tampered = text.replace(row, row.replace(" | ", " | 9", 1), 1)
    assert doc_tables.render(tampered, ROOT) != tampered


def test_every_deep_figure_has_its_csv_and_sweep_file():
    """docs/figures/STEM.png of the deep side <-> docs/results/STEM.csv and sweeps/STEM.toml."""
    from paper_figures.committed import WITHOUT_RUNS, stems

    theory = {"chains", "exponents", "pl_vs_multimodal", "regret_per_episode", "regret_vs_T",
              "testbed_exponents", "testbed_regret", "testbed-rl_regret", "tstar_ablation",
              "assumptions_theory", "assumptions_trap", "assumptions_tstar", "assumptions_d"}
    figures = {p.stem for p in (ROOT / "docs/figures").glob("*.png")} - theory - set(WITHOUT_RUNS)
    assert figures == set(stems()), sorted(figures ^ set(stems()))
    assert all((ROOT / "docs/results" / f"{stem}.csv").is_file() for stem in WITHOUT_RUNS)



def test_a_solved_table_counts_the_seeds_at_the_end_and_at_any_evaluation():
    import numpy as np

    from paper_figures.doc_tables import solved_summary
    returns = np.array([[10.0, 95.0, 20.0],      # solves once, then forgets
                        [0.0, 50.0, 91.0],       # solves at the end
                        [-1.0, -0.5, -0.2]])     # never
    rows = solved_summary({"A": (np.array([1, 2, 3]), returns)}, 90)
    assert rows[2] == "| A | 3 | 1 of 3 | 2 of 3 | 95.0 |"
