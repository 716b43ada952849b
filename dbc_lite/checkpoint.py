"""Saved models (book chapter "DBC"): one file per model with its weights, the
normalizers of its data, the settings that rebuild it and a manifest (kind, task, sizes,
library version), so that a loaded model acts as the saved one did and loading it as
another kind or for another task is a clear error. A ``torch.save`` of plain tensors,
read with ``weights_only=True`` (no code runs on load), written atomically. Each model
class has ``save(path, task=None)`` and ``load(path, task=None)``.
"""

from __future__ import annotations

from pathlib import Path

import torch

import dbc_lite
from dbc_lite.files import atomic_write

FORMAT = 1


class CheckpointError(ValueError):
    """A file that is not a saved model of the kind or task asked for."""


def save(path: str | Path, kind: str, state_dict: dict, settings: dict, obs_dim: int,
         action_dim: int, task: str | None = None,
         normalizers: dict | None = None, extra: dict | None = None) -> Path:
    """Write a checkpoint of a model of ``kind`` (``"policy"``...) atomically: its weights,
    the ``settings`` its constructor needs besides the ``normalizers`` (``{"obs", "action"}``),
    the ``task`` (checked on load when both name one), ``extra`` tensors (a sampler's
    random state). Returns its path."""
    if task is not None:
        from dbc_lite.envs import get_task  # checks the id and the sizes

        _check_sizes(get_task(task), obs_dim, action_dim, path, "save")
    payload = {
        "manifest": {"format": FORMAT, "kind": kind, "task": task, "obs_dim": obs_dim,
                     "action_dim": action_dim, "dbc_lite_version": dbc_lite.__version__},
        "settings": settings,
        "normalizers": {k: n.stats() for k, n in (normalizers or {}).items()},
        # On the CPU, so that a model saved on a GPU loads anywhere.
        "state_dict": {k: v.detach().cpu().clone() for k, v in state_dict.items()},
        "extra": extra or {},
    }
    return atomic_write(path, lambda f: torch.save(payload, f))


def load(path: str | Path, kind: str, task: str | None = None) -> dict:
    """Read a checkpoint of ``kind``, for ``task`` when one is given.

    Returns:
        The payload: ``manifest``, ``settings``, ``normalizers`` (each as its
        ``Normalizer.stats()``, which ``Normalizer.from_saved`` reads back), ``state_dict``
        and ``extra``.

    Raises:
        CheckpointError: a missing file, a file that is not a dbc_lite checkpoint, one of
            another kind, or one whose task or sizes are not ``task``'s.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path} does not exist (no saved model there)")
    try:
        payload = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as e:  # torch's unpickler raises many kinds on a foreign file
        raise CheckpointError(f"{path} is not a dbc_lite checkpoint (a file written by a "
                              f"model's save()): {str(e).splitlines()[0]}") from None
    manifest = payload.get("manifest") if isinstance(payload, dict) else None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a dbc_lite checkpoint of format {FORMAT} "
                              "(it has no manifest, or another format)")
    if manifest["kind"] != kind:
        raise CheckpointError(f"{path} holds a model of kind {manifest['kind']!r}, not "
                              f"{kind!r}: load it with "
                              f"{KINDS.get(manifest['kind'], 'its class')}.load")
    if task is not None:
        from dbc_lite.envs import get_task

        if manifest["task"] is not None and manifest["task"] != task:
            raise CheckpointError(f"{path} holds a model for task {manifest['task']!r}, "
                                  f"not {task!r}")
        _check_sizes(get_task(task), manifest["obs_dim"], manifest["action_dim"], path, "load")
    return payload


def _check_sizes(task, obs_dim: int, action_dim: int, path, verb: str) -> None:
    if (obs_dim, action_dim) != (task.obs_dim, task.action_dim):
        raise CheckpointError(
            f"cannot {verb} {path} for task {task.id!r}: the model maps {obs_dim} "
            f"observations to {action_dim} actions, the task has {task.obs_dim} and "
            f"{task.action_dim}")


def build(cls, *args, **kwargs):
    """``cls(*args, **kwargs)`` without drawing from torch's global random stream (its
    weights are about to be replaced), so that loading a model changes no later number."""
    with torch.random.fork_rng(devices=[]):
        return cls(*args, **kwargs)


KINDS = {"policy": "dbc_lite.core.policy.Policy",
         "diffusion_guide": "dbc_lite.core.guide.DiffusionGuide",
         "implicit_bc": "dbc_lite.baselines.ImplicitBC",
         "diffusion_policy": "dbc_lite.baselines.DiffusionPolicy"}
