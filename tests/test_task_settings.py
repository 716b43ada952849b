"""Each setting has one home (dbc_lite.task_settings): the budgets, the registry and the
from-scratch page train with the table's values, and each authors' value names the file of
their repository it comes from."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

from dbc_book.budget import BUDGETS
from dbc_book.registry import TASKS
from dbc_lite import from_scratch, task_settings
from dbc_lite.task_settings import AUTHORS_TASKS, MAZE, SETTINGS


def test_the_book_budget_and_the_from_scratch_page_train_at_the_book_maze_settings():
    book, t = BUDGETS["book"], MAZE.training
    assert (book.policy_steps, book.policy_lr, book.dm_steps, book.dm_lr, book.eval_episodes,
            book.demo_episodes, book.batch_size) == (
        t.policy_steps, t.policy_lr, t.dm_steps, t.dm_lr, t.eval_episodes, t.demo_episodes,
        t.batch_size)
    args = from_scratch.Args()
    assert (args.dm_steps, args.dm_lr, args.policy_steps, args.lr, args.lam, args.batch_size,
            args.n_steps, args.eval_episodes) == (
        t.dm_steps, t.dm_lr, t.policy_steps, t.policy_lr, MAZE.lam, t.batch_size,
        MAZE.diffusion_steps, t.eval_episodes)


def test_the_paper_budget_trains_maze_at_the_authors_settings():
    paper, authors = BUDGETS["paper"], AUTHORS_TASKS["maze"]
    assert (paper.policy_steps, paper.policy_lr, paper.dm_steps, paper.dm_lr) == (
        authors.steps, authors.lr, authors.dm_steps, authors.dm_lr) == (
        2000 * 144, 5e-5, 8000 * 145, 1e-4)  # 18,525 pairs: 144 full batches, 145 in all
    assert paper.benchmark.tasks is AUTHORS_TASKS


def test_every_registry_entry_reads_its_task_settings():
    for task_id, entry in TASKS.items():
        s = SETTINGS[task_id]
        assert (entry.lam, entry.policy, entry.dm, entry.n_counter) == (
            s.lam, s.policy, s.dm, s.n_counter), task_id
        assert entry.authors_lam == s.authors.lam
    assert (TASKS["maze"].lam, TASKS["maze"].authors_lam) == (5.0, 30.0)


def test_each_authors_value_names_the_file_it_comes_from():
    """Every keyword of a ``TaskSizes(...)`` in the table stands on a line whose comment
    names a source: one of their configuration files, their README or a dataset."""
    source = Path(task_settings.__file__).read_text()
    lines = source.splitlines()
    fields = {f.name for f in dataclasses.fields(task_settings.TaskSizes)} - {"batch_size"}
    calls = [n for n in ast.walk(ast.parse(source)) if isinstance(n, ast.Call)
             and getattr(n.func, "id", None) == "TaskSizes"]
    assert len(calls) == 3  # MAZE, FETCHPICK (FETCHPUSH takes its), WALKER
    for call in calls:
        assert {k.arg for k in call.keywords} == fields
        for k in call.keywords:
            if k.arg == "eval_episodes":  # one comment above the table says where from
                continue
            comment = lines[k.value.lineno - 1].partition("#")[2]
            assert any(s in comment for s in ("configs/", "README", ".pt", "the paper")), (
                k.arg, lines[k.value.lineno - 1])
