"""An experiment's run as independent pieces (dbc_book.experiments.base.run_pieces) and
those pieces as Ray tasks (dbc_book.fanout, ``reproduce --jobs N``): each piece gives the
same rows whatever ran before it, joined in order they are the sequential run, and
``--jobs 2`` writes the rows of one job. Without ray, ``--jobs`` says how to install it."""

from __future__ import annotations

import sys
from dataclasses import replace

import pytest

from dbc_book import results, resume
from dbc_book.budget import get_budget
from dbc_book.experiments import EXPERIMENTS, get_experiment
from dbc_book.experiments.base import Recorder
from dbc_book.experiments.maze import STACKED_BC

SMOKE = get_budget("smoke")
# Every experiment in seconds: a few steps and episodes, the smoke budget's shapes, and
# two seeds, so that an experiment of seeds has two pieces.
TINY = replace(SMOKE, seeds=(1, 2), eval_episodes=1, demo_episodes=4, dm_steps=5,
               policy_steps=10, batch_size=16,
               benchmark=replace(SMOKE.benchmark, steps=5, dm_steps=5, fetch_transitions=100,
                                 eval_episodes=1, ibc_samples=8))
# The cells of the experiments of cells run here (WALKER's episodes are the slow ones;
# Implicit BC's and Diffusion Policy's pieces are those of ibc_search and dp_steps).
CELLS = (["maze", "fetch_push"], ["BC", "DBC"])
# Experiments of one piece: nothing to reorder (inference times its methods one after
# another, in one piece).
ONE_PIECE = ("inference",)
# Experiments of many pieces, run here in part: two points of each task (of 7), and one
# seed of each of the 7 variants (of 14 pieces); every part still has pieces before it.
POINTS = {"data_size": ["maze:10", "fetch_pick:25%"]}
ONE_SEED = ("protocol_study",)


def _cells(experiment):
    return experiment.select(*CELLS) if experiment.cells else None


def _without_seconds(runs: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if not k.endswith("seconds")} for r in runs]


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(set(EXPERIMENTS) - set(ONE_PIECE)))
def test_pieces_run_alone_in_reverse_order_give_the_sequential_run(name, official_dir,
                                                                   monkeypatch):
    """Each piece run into its own recorder, the last first (as a Ray worker may run them,
    after any other piece), then joined in order: the sequential run's rows, exactly."""
    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))
    experiment = get_experiment(name)
    config = experiment.config.from_budget(
        replace(TINY, seeds=(1,)) if name in ONE_SEED else TINY)
    if hasattr(config, "dm_samples"):  # the spiral's 1,000-step DDPM sampling, shortened
        config = replace(config, dm_samples=16)
    cells, points = _cells(experiment), POINTS.get(name)
    if cells:
        sequential, seq_runs = experiment.run(config, False, *cells)
    elif points:
        sequential, seq_runs = experiment.run(config, False, points)
    else:
        sequential, seq_runs = experiment.run(config, False)
    pieces = experiment.split(config, cells, points)
    assert len(pieces) >= 2
    alone = {}
    for piece in reversed(pieces):
        alone[piece] = Recorder(experiment.rows_as or name)
        experiment.run_piece(config, piece, alone[piece])
    joined = Recorder(experiment.rows_as or name)
    for piece in pieces:
        joined.extend(alone[piece].rows, alone[piece].runs)
    df, runs = joined.result()
    assert len(df) == len(sequential) > 0
    assert results.same_rows(df, sequential)
    assert _without_seconds(runs) == _without_seconds(seq_runs)


def test_an_experiment_of_one_piece_is_run_whole():
    for name in ONE_PIECE:
        experiment = get_experiment(name)
        assert len(experiment.split(experiment.config.from_budget(get_budget("book")))) == 1


def test_the_pieces_of_cells_follow_the_sequential_order():
    experiment = get_experiment("benchmark")
    config = experiment.config.from_budget(SMOKE)
    pieces = experiment.split(config, experiment.select(["fetch_push", "maze"], ["dbc", "bc"]))
    # The configuration's order of tasks and methods, whatever order they were asked in.
    assert pieces == [("maze", "BC", 1), ("maze", "DBC", 1), ("fetch_push", "BC", 1),
                      ("fetch_push", "DBC", 1)]
    lam = get_experiment("lambda").config.from_budget(get_budget("book"))
    # the stacked BC of every seed, then the seeds in order (at book, the study's 5)
    assert get_experiment("lambda").split(lam) == [STACKED_BC, 1, 2, 3, 4, 5]


def test_jobs_without_ray_fails_at_once_saying_how_to_install_it(monkeypatch, refused):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    err = refused("--jobs", "2")
    assert "ray is not installed" in err and 'pip install -e ".[cluster]"' in err
    assert "ray is not installed" in refused("--ray-address", "auto")


def test_models_are_not_saved_from_ray_tasks(tmp_path):
    pytest.importorskip("ray", reason="ray is not installed (the cluster extra)")
    from dbc_book.preflight import preflight

    with pytest.raises(ValueError, match="--save-models keeps the models"):
        preflight("maze", "smoke", tmp_path, save_models=tmp_path / "models", jobs=2)


@pytest.mark.slow
@pytest.mark.xdist_group("ray")  # one local Ray at a time
def test_jobs_2_writes_the_rows_of_one_job(official_dir, monkeypatch, tmp_path):
    """The maze experiment (4 pieces: our data and the authors', 2 seeds; TINY's steps)
    with one job and as two Ray tasks on a local Ray: the same CSV apart from timing
    metrics, the same runs in the same order, and the same training losses (what a smoke
    reference records) piece by piece."""
    pytest.importorskip("ray", reason="ray is not installed (the cluster extra)")
    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))
    one, one_provenance = results.run("maze", TINY, progress=False)
    store = resume.PieceStore(tmp_path / "pieces")  # each piece kept as its task ends
    with resume.keeping(store):
        two, two_provenance = results.run("maze", TINY, progress=False, jobs=2)
    assert store.count() == 4
    assert len(one) == len(two) == 48
    assert results.same_rows(one, two)
    assert not results.same_rows(one, two.assign(value=two.value + 1e-9))  # it can fail
    assert _without_seconds(one_provenance["runs"]) == _without_seconds(
        two_provenance["runs"])
    assert two_provenance["loss_traces"] == one_provenance["loss_traces"]
    assert len(one_provenance["loss_traces"]) == 4 * 4  # a DDPM and 3 policies per piece
    assert two_provenance["fanout"] == {"jobs": 2, "ray_address": "local", "pieces": 4}
    assert two_provenance["config_hash"] == one_provenance["config_hash"]
    # Rerun with every piece kept: no Ray task starts, and the rows are the same.
    import ray
    monkeypatch.setattr(ray, "init", lambda *a, **k: pytest.fail("Ray started"))
    again = resume.PieceStore(tmp_path / "pieces")
    with resume.keeping(again):
        three, three_provenance = results.run("maze", TINY, progress=False, jobs=2)
    assert len(again.taken) == 4 and results.same_rows(one, three)
    assert three_provenance["loss_traces"] == one_provenance["loss_traces"]


def test_a_dead_worker_is_one_line_naming_the_piece_and_the_kept_pieces(tmp_path):
    """A Ray worker that died (here: stopped too long, and killed at its ping timeout) is
    reported in one line, with where the finished pieces are kept; an error raised by the
    piece's own code comes through unchanged."""
    from types import SimpleNamespace

    from dbc_book.fanout import PieceFailed
    from dbc_book.fanout import task_result

    class WorkerCrashedError(Exception):
        pass

    def get(ref):
        raise ref

    ray = SimpleNamespace(get=get, exceptions=SimpleNamespace(
        WorkerCrashedError=WorkerCrashedError))
    store = resume.PieceStore(tmp_path / "pieces")
    store.put(("c", 1), [], [], [])
    with pytest.raises(PieceFailed) as failed:
        task_result(ray, WorkerCrashedError("The worker died unexpectedly.\nmore"),
                    ("c", 6), store)
    message = str(failed.value)
    assert "('c', 6)" in message and "The worker died unexpectedly." in message
    assert "more" not in message and f"1 pieces finished so far are kept in {store.folder}" in message
    with pytest.raises(ZeroDivisionError):
        task_result(ray, ZeroDivisionError("a bug"), ("c", 6), store)
