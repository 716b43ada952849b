"""The device setting (dbc_lite.device; book chapter "Introduction"): how it is resolved,
that CUDA asked for where there is none fails before any work, and that the CPU path it
adds computes what the library computed without it. These run on the CPU, the same code
path a GPU run takes with another device."""

from __future__ import annotations

import pytest
import torch

from dbc_book import provenance

from dbc_lite import device
from dbc_lite.baselines import DiffusionPolicy, train_diffusion_policy
from dbc_lite.checkpoint import CheckpointError
from dbc_lite.core.demonstrations import normalized_pairs
from dbc_lite.guides import DiffusionGuide
from dbc_lite.stacked_training import Member, train_policies_batched
from dbc_lite.core.policy import train_policy
from dbc_lite.validate import InputError


def _pretend_cuda(monkeypatch, available: bool):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: available)


@pytest.mark.parametrize("budget, cuda, expected", [
    ("smoke", False, "cpu"), ("book", False, "cpu"), ("paper", False, "cpu"),
    ("smoke", True, "cpu"), ("book", True, "cpu"), ("paper", True, "cuda"),
    (None, True, "cpu"),  # no budget named: the default budget, book
])
def test_the_default_is_cuda_at_the_paper_budget_where_there_is_one(monkeypatch, budget,
                                                                     cuda, expected):
    monkeypatch.delenv("DBC_LITE_BUDGET", raising=False)
    _pretend_cuda(monkeypatch, cuda)
    assert device.resolve(None, budget) == torch.device(expected)


def test_the_environment_variable_and_then_the_flag_override_the_default(monkeypatch):
    _pretend_cuda(monkeypatch, True)
    monkeypatch.setenv(device.ENV_VAR, "cpu")
    assert device.resolve(None, "paper") == torch.device("cpu")
    monkeypatch.setenv(device.ENV_VAR, "cuda")
    assert device.resolve("cpu", "smoke") == torch.device("cpu")
    assert device.resolve(None, "smoke") == torch.device("cuda")
    monkeypatch.setenv("DBC_LITE_BUDGET", "paper")
    monkeypatch.delenv(device.ENV_VAR)
    assert device.current() == torch.device("cuda")  # outside any block: the environment


@pytest.mark.parametrize("requested, message", [
    ("cuda", "sees no CUDA GPU"), ("cuda:0", "sees no CUDA GPU"),
    ("tpu", "unknown device 'tpu'"), ("meta", "not supported"),
])
def test_a_device_that_cannot_be_used_is_a_clear_error(monkeypatch, requested, message):
    _pretend_cuda(monkeypatch, False)
    with pytest.raises(InputError, match=message):
        device.resolve(requested)
    monkeypatch.setenv(device.ENV_VAR, requested)
    with pytest.raises(InputError, match=f"from {device.ENV_VAR}"):
        device.current()


def test_cuda_without_cuda_stops_reproduce_before_any_work(monkeypatch, refused):
    _pretend_cuda(monkeypatch, False)
    assert "'cuda' (from --device) was requested" in refused("--device", "cuda")


def test_using_sets_the_device_of_a_block_and_restores_it(monkeypatch):
    _pretend_cuda(monkeypatch, False)
    assert device.current() == torch.device("cpu")
    with device.using("cpu") as on:
        assert on == device.current() == torch.device("cpu")
        assert device.generator(3).device == torch.device("cpu")
    with pytest.raises(InputError):
        with device.using("cuda"):
            pass
    assert device.current() == torch.device("cpu")


def test_a_cpu_generator_draws_what_torch_generator_draws():
    ours = torch.randn(5, generator=device.generator(7, torch.device("cpu")))
    assert torch.equal(ours, torch.randn(5, generator=torch.Generator().manual_seed(7)))


def _state(module) -> dict:
    return {k: v.clone() for k, v in module.state_dict().items()}


def _equal(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_training_on_the_explicit_cpu_equals_the_default(maze_demos_20):
    """DBC (a guide, a policy), stacked BC and Diffusion Policy, trained with
    ``using("cpu")`` and without any setting: the same weights, bit for bit."""
    def train():
        states, actions, _, _ = normalized_pairs(maze_demos_20)
        guide = DiffusionGuide(states.shape[1], actions.shape[1], width=32, depth=2)
        guide.fit(states, actions, 30, 1e-3, 32, seed=1, progress=False)
        dbc, history = train_policy(maze_demos_20, 30, 1e-3, guide=guide, lam=5.0,
                                    batch_size=32, width=32, depth=2, seed=1, progress=False)
        stacked, _ = train_policies_batched(maze_demos_20, 30, 1e-3, [Member(1), Member(2)],
                                            batch_size=32, width=32, depth=2, progress=False)
        dp, _ = train_diffusion_policy(maze_demos_20, 20, 1e-3, 32, width=32, depth=2,
                                       n_steps=10, seed=1, progress=False)
        actions_dp = dp.act(maze_demos_20.obs[:4])
        return ([_state(guide.ddpm), _state(dbc), *map(_state, stacked), _state(dp)],
                history["total"], actions_dp)

    default = train()
    with device.using("cpu"):
        explicit = train()
    assert all(_equal(a, b) for a, b in zip(default[0], explicit[0]))
    assert default[1] == explicit[1]
    assert (default[2] == explicit[2]).all()


def test_models_and_their_generators_are_on_the_current_device(maze_demos_20):
    with device.using("cpu"):
        policy, _ = train_policy(maze_demos_20, 2, 1e-3, batch_size=8, width=8, depth=1,
                                 progress=False)
        dp = DiffusionPolicy(*normalized_pairs(maze_demos_20)[2:], n_steps=5, width=8)
    assert {p.device for p in policy.parameters()} == {torch.device("cpu")}
    assert dp.generator.device == dp.betas.device == torch.device("cpu")


def test_the_provenance_records_the_device():
    assert provenance.machine(torch.device("cpu"))["device"] == "cpu"


def test_a_sampler_saved_on_another_device_says_where_to_load_it(maze_demos_20, tmp_path):
    dp, _ = train_diffusion_policy(maze_demos_20, 2, 1e-3, 8, width=8, depth=1, n_steps=5,
                                   progress=False)
    path = dp.save(tmp_path / "dp.pt", task="maze")
    payload = torch.load(path, weights_only=True)
    assert {v.device for v in payload["state_dict"].values()} == {torch.device("cpu")}
    payload["extra"]["generator_device"] = "cuda"  # as a GPU run would have saved it
    torch.save(payload, path)
    with pytest.raises(CheckpointError, match="random state of a cuda sampler"):
        DiffusionPolicy.load(path, task="maze")
