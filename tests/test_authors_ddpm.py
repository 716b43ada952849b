"""The authors' trained MAZE diffusion model, read into our DDPM
(:mod:`dbc_book.authors_ddpm`; chapter "DBC"): its loss on ``maze.pt``'s
expert pairs is the one its publishers measured, and it is not if the frame, the
normalization or the noise schedule is wrong."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dbc_lite import data
from dbc_lite.core import demonstrations
from dbc_lite.data import DatasetError, load_official
from dbc_lite.core.diffusion import register_schedule, sigmoid_beta_schedule
from dbc_lite.envs import d4rl_to_pointmaze
from dbc_book import authors_ddpm
from dbc_book.authors_ddpm import authors_maze_guide, pointmaze_to_d4rl
from dbc_lite.core.policy import train_policy
from dbc_lite.protocols import get_protocol
from dbc_lite.validate import InputError

OFFSET = get_protocol("maze", "authors").d4rl_offset
# The diffusion loss of maze_ddpm.pt over all of maze.pt's pairs, 20 draws of step and
# noise, as measured with a plain reimplementation of the authors' MLPDiffusion (the
# dataset folder's README): expert pairs, and the same with the actions shuffled, for
# actions standardized as it was trained (and as the authors' DBC feeds it), and for raw
# actions, which no one's code feeds it.
PUBLISHED = {("standardized", False): 0.315, ("standardized", True): 0.355,
             ("raw", False): 0.331, ("raw", True): 0.359}
TOLERANCE = 0.005
DRAWS = 20


@pytest.fixture(scope="module")
def ddpm_dir(official_dir):
    if not (official_dir / "maze_ddpm.pt").is_file():
        pytest.skip(f"maze_ddpm.pt is not in {official_dir} (the authors' "
                    f"{data.official_url('maze_ddpm')})")
    return official_dir


@pytest.fixture(scope="module")
def maze(ddpm_dir):
    """maze.pt in PointMaze's frame under the authors' protocol, and its pairs standardized
    by the book's normalizers (what the policy's training loop hands a guide)."""
    demos = load_official("maze", data_dir=ddpm_dir, d4rl_offset=OFFSET)
    guide = authors_maze_guide(demos, OFFSET, data_dir=ddpm_dir)
    states = guide.obs_normalizer.normalize(torch.as_tensor(demos.obs))
    actions = guide.action_normalizer.normalize(torch.as_tensor(demos.actions))
    return demos, states, actions


@pytest.fixture(scope="module")
def right(maze, ddpm_dir) -> float:
    """The loss on the expert's pairs, loaded and fed as the book does (shared: the tests
    below set each wrong reading against it)."""
    demos, states, acts = maze
    return _loss(authors_maze_guide(demos, OFFSET, data_dir=ddpm_dir), states, acts, False)


def _loss(guide, states, actions, shuffled: bool, seed: int = 0) -> float:
    g = torch.Generator().manual_seed(seed)
    if shuffled:
        actions = actions[torch.randperm(len(actions), generator=g)]
    return guide.score(states, actions, DRAWS, g).mean().item()


@pytest.mark.parametrize("actions", ["standardized", "raw"])
def test_loss_on_expert_and_shuffled_pairs_is_the_published_one(maze, ddpm_dir, right,
                                                                actions):
    demos, states, acts = maze
    guide = authors_maze_guide(demos, OFFSET, actions, data_dir=ddpm_dir)
    for shuffled in (False, True):
        loss = (right if (actions, shuffled) == ("standardized", False)
                else _loss(guide, states, acts, shuffled))
        assert loss == pytest.approx(
            PUBLISHED[(actions, shuffled)], abs=TOLERANCE), (actions, shuffled)


def test_a_wrong_frame_or_normalization_changes_the_loss(maze, ddpm_dir, right, monkeypatch):
    demos, states, acts = maze
    # The frame skipped: PointMaze's numbers fed as if they were D4RL's.
    with monkeypatch.context() as m:
        m.setattr(authors_ddpm, "pointmaze_to_d4rl", lambda obs, act, offset: (obs, act))
        skipped = authors_maze_guide(demos, OFFSET, data_dir=ddpm_dir)
        assert _loss(skipped, states, acts, False) > right + 0.1
    # The particle offset forgotten (the positions 0.2 off in both axes).
    no_offset = authors_maze_guide(demos, 0.0, data_dir=ddpm_dir)
    assert _loss(no_offset, states, acts, False) > right + 0.005
    # The book's normalizers in place of maze.pt's (D4RL frame) own: the rotation's signs
    # and the offset's shift then stay in the standardized numbers.
    ours = authors_maze_guide(demos, OFFSET, data_dir=ddpm_dir)
    ours.model_obs, ours.model_actions = ours.obs_normalizer, ours.action_normalizer
    ours._stats[4:] = [t for n in (ours.obs_normalizer, ours.action_normalizer)
                       for t in (n.mean, n.std)]
    assert _loss(ours, states, acts, False) > right + 0.05
    # Raw actions score the expert's pairs worse than standardized ones: it tells them apart.
    raw = authors_maze_guide(demos, OFFSET, "raw", data_dir=ddpm_dir)
    assert _loss(raw, states, acts, False) > right + 0.008


def test_the_noise_schedule_is_the_one_it_was_trained_with(maze, ddpm_dir, right):
    demos, states, acts = maze
    guide = authors_maze_guide(demos, OFFSET, data_dir=ddpm_dir)
    theirs = sigmoid_beta_schedule(rescaled=False)
    assert torch.equal(guide.ddpm.betas, theirs)
    assert theirs[0].item() == pytest.approx(1e-4 + 0.0199 * torch.sigmoid(
        torch.tensor(-6.0)).item(), rel=1e-5)
    register_schedule(guide.ddpm, sigmoid_beta_schedule())  # the book's rescaled one
    assert _loss(guide, states, acts, False) > right + 0.003


@pytest.mark.parametrize("offset", [0.0, OFFSET])
def test_the_frame_map_inverts_the_books_reading_of_maze_pt(ddpm_dir, offset):
    raw = torch.load(ddpm_dir / "maze.pt", weights_only=True)
    obs, act = d4rl_to_pointmaze(raw["obs"].numpy(), raw["actions"].numpy(), offset=offset)
    back_obs, back_act = pointmaze_to_d4rl(torch.as_tensor(obs), torch.as_tensor(act), offset)
    np.testing.assert_allclose(back_obs.numpy(), raw["obs"].numpy(), atol=1e-5)
    np.testing.assert_array_equal(back_act.numpy(), raw["actions"].numpy())


def test_its_weights_are_the_files(ddpm_dir):
    raw = torch.load(ddpm_dir / "maze_ddpm.pt", map_location="cpu", weights_only=True)
    net = authors_ddpm.load_authors_maze_ddpm(ddpm_dir).eps_net
    assert torch.equal(net.inputs[1].weight, raw["linears.2.weight"])
    assert torch.equal(net.output.bias, raw["linears.8.bias"])
    assert torch.equal(net.step_embeddings[2].weight, raw["step_embeddings.2.weight"])
    assert len(net.inputs) == 3  # linears.6 is never called by their forward pass
    assert not any(p.requires_grad for p in net.parameters())


def test_as_a_guide_it_trains_a_policy_and_its_loss_is_zero_on_expert_actions(maze, ddpm_dir):
    demos, states, acts = maze
    guide = authors_maze_guide(demos, OFFSET, data_dir=ddpm_dir)
    g = torch.Generator().manual_seed(1)
    assert guide.loss(states[:256], acts[:256], acts[:256], g).item() == 0.0
    worse = torch.stack([acts[:256], -acts[:256]])  # stacked: the expert, and its opposite
    stacked = guide.stacked_loss(states[:256], worse, acts[:256],
                                 torch.Generator().manual_seed(1))
    assert stacked[0].item() == 0.0 and stacked[1].item() > 0.01
    policy, history = train_policy(demos, 20, 1e-3, guide=guide, lam=30.0,
                                   seed=0, progress=False)
    assert np.isfinite(history["total"]).all() and max(history["dm_loss"]) > 0


def test_bad_inputs_and_files_are_refused_before_any_work(maze, ddpm_dir, tmp_path):
    demos = maze[0]
    with pytest.raises(InputError, match="actions must be one of"):
        authors_maze_guide(demos, OFFSET, "normalized", data_dir=ddpm_dir)
    wide = demonstrations.Demonstrations(np.zeros((4, 7)), np.zeros((4, 2)), [4])
    with pytest.raises(InputError, match=r"6 \+ 2 numbers.*7 \+ 2"):
        authors_maze_guide(wide, OFFSET, data_dir=ddpm_dir)
    with pytest.raises(DatasetError, match="maze_ddpm.pt does not exist"):
        authors_ddpm.load_authors_maze_ddpm(tmp_path)
    (tmp_path / "maze_ddpm.pt").write_bytes(b"not the model")
    with pytest.raises(DatasetError, match="expected " + data.OFFICIAL_SHA256["maze_ddpm"]):
        authors_ddpm.load_authors_maze_ddpm(tmp_path)
    with pytest.raises(DatasetError, match=r"lacks linears\.0\.bias: it is not the authors"):
        authors_ddpm._their_state_dict({"linears.0.weight": torch.zeros(128, 8)})
    assert data.official_url("maze_ddpm").endswith(
        "72fd19c9ce8ec27b4ab9ee6dfc65f72670bd570f/data/dm/trained_models/maze_ddpm.pt")
