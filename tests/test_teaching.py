"""The stored teaching models (chapters 1-5; :mod:`dbc_book.teaching`): the chapters'
figures draw models trained at the book budget, never a quick-check (smoke) model, and
``check-results`` notices a stored model that changed by one byte."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from dbc_book import notebook, teaching
from dbc_book.reproduction import check_results
from dbc_book.results import results_dir

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
TRAINS = re.compile(r"train_policy\(|\.fit\(|fit_guide\(|maze_guide\(|three_policies\(|"
                    r"train_policies_batched\(")


@pytest.fixture(scope="module")
def smoke_set(tmp_path_factory):
    """The generalization set trained at the smoke budget into a scratch folder (seconds)."""
    folder = tmp_path_factory.mktemp("teaching")
    teaching.train_and_store("generalization", "smoke", folder, progress=False)
    return folder


def test_a_stored_smoke_set_verifies_but_no_chapter_can_load_it(smoke_set):
    problems = teaching.check_models(smoke_set, budget_name="smoke")
    assert [p for p in problems if "generalization" in p] == []  # the one set stored here
    with pytest.raises(teaching.TeachingModelError, match="book"):
        teaching.load_set("generalization", smoke_set, budget_name="smoke")
    # and at the book budget this folder has nothing: the error names the command
    with pytest.raises(teaching.TeachingModelError, match="teaching-models"):
        teaching.load_set("generalization", smoke_set)


def test_a_changed_byte_in_a_stored_model_fails_the_check(smoke_set, tmp_path):
    folder = tmp_path / "models"
    folder.mkdir()
    for f in (smoke_set / "models").iterdir():
        (folder / f.name).write_bytes(f.read_bytes())
    victim = folder / "generalization-smoke-bc.pt"
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 1
    victim.write_bytes(bytes(data))
    problems = [p for p in teaching.check_models(tmp_path, budget_name="smoke")
                if "generalization" in p]
    assert len(problems) == 1 and "generalization-smoke-bc.pt" in problems[0] \
        and "sha256" in problems[0]


def test_a_figure_refuses_a_model_trained_in_the_notebook_or_at_smoke(smoke_set):
    from dbc_lite.core.policy import Policy

    trained_here = Policy.load(smoke_set / "models" / "generalization-smoke-bc.pt")
    with pytest.raises(teaching.TeachingModelError, match="trained here"):
        notebook.drawn_from(trained_here)
    meta = json.loads((smoke_set / "models" / "generalization-smoke.json").read_text())
    trained_here.teaching = teaching.Teaching("generalization", "bc", meta["budget"], 1,
                                              300, 300, meta["date"], None, None)
    with pytest.raises(teaching.TeachingModelError, match="smoke"):
        notebook.drawn_from(trained_here)


def test_the_repositorys_teaching_models_are_stored_at_the_book_budget_and_verify():
    assert teaching.check_models(results_dir()) == []
    assert not [p for p in check_results() if "models" in p]
    for name in teaching.SETS:
        models = teaching.load_set(name)
        for key, model in models.items():
            if key in ("curves", "provenance"):
                continue
            assert model.teaching.budget == "book" and model.teaching.policy_steps == 10_000


def test_the_maze_ddpm_samples_actions_inside_the_action_box():
    """Chapter 2, Fig. 7: the stored DDPM's action samples lie in [-1, 1]^2 (a model
    trained at the smoke budget spread them from -130 to +110)."""
    import torch

    guide = teaching.load_set("maze")["guide"]
    samples = guide.ddpm.sample(1000, generator=torch.Generator().manual_seed(0))
    actions = guide.action_normalizer.denormalize(samples[:, 6:]).numpy()
    assert (abs(actions) <= 1.5).mean() > 0.99


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_teaching_cells_load_stored_models_and_never_train(path):
    """A cell tagged ``teaching`` draws stored models (and says which, through
    ``notebook.drawn_from``); a chapter that trains its models does so in untagged cells,
    whose committed outputs come from the default settings (test_notebook_outputs)."""
    cells = json.loads(path.read_text())["cells"]
    teaching_cells = [c for c in cells if "teaching" in c["metadata"].get("tags", [])]
    for cell in teaching_cells:
        source = re.sub(r"#.*", "", "".join(cell["source"]))  # comments may name the call
        assert not TRAINS.search(source), f"{path.name}: a teaching cell trains: {source[:80]!r}"
    loaded = "\n".join("".join(c["source"]) for c in cells)
    if teaching_cells:
        assert "notebook.teaching_models(" in loaded
