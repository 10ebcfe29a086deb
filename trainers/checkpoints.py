"""The torch side of a run folder: model files and training-state checkpoints (paths: :mod:`trainers.runfolder`).

A model file (``final/model.pt``, ``checkpoints/best.pt``) holds ``spec`` (the
:class:`~trainers.model_spec.ModelSpec` as a dict), ``state`` (the model's state dict) and
the run's metadata (:func:`trainers.runfolder.model_meta`, plus ``iteration``). A training
checkpoint (``checkpoints/latest.pt``) holds what :func:`trainers.run.train_phase` needs to
resume exactly. Both hold only tensors and plain Python values, so
``torch.load(weights_only=True)`` reads them; both are written atomically.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch

from simcore.atomic import atomic_write_bytes
from trainers.algorithms import Pretrained
from trainers.model_spec import ModelSpec
from trainers.models import ActorCritic
from trainers.runfolder import RunError, final_model_path


def atomic_torch_save(obj: Any, path: Path) -> None:
    """``torch.save(obj)`` to ``path`` atomically."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def load_checkpoint(path: Path) -> dict[str, Any]:
    """A training checkpoint (or model file) as stored."""
    payload: dict[str, Any] = torch.load(path, map_location="cpu", weights_only=True)
    return payload


def model_payload(model: ActorCritic, meta: dict[str, Any]) -> dict[str, Any]:
    """What a model file holds: the spec, the state dict and ``meta``."""
    return {"spec": model.spec.to_dict(), "state": model.state_dict(), **meta}


def load_model_file(path: Path) -> tuple[ActorCritic, dict[str, Any]]:
    """The model stored by :func:`model_payload` (in eval mode) and its metadata."""
    if not path.is_file():
        raise RunError(f"model file {str(path)!r} does not exist")
    payload = load_checkpoint(path)
    model = ActorCritic(ModelSpec.from_dict(payload["spec"]))
    model.load_state_dict(payload["state"])
    model.eval()
    meta = {k: v for k, v in payload.items() if k not in ("spec", "state")}
    return model, meta


def pretrained_model_path(pretrained: Pretrained) -> Path:
    """The first of ``pretrained``'s phase folders whose final model is of its stage."""
    for directory in pretrained.directories:
        candidate = final_model_path(directory)
        if candidate.is_file():
            _, meta = load_model_file(candidate)
            if meta.get("stage") == pretrained.stage:
                return candidate
    looked = " and ".join(repr(str(final_model_path(d))) for d in pretrained.directories)
    raise RunError(f"no finished {pretrained.description} under {str(pretrained.directories[0])!r} "
                   f"(looked for {looked} with stage {pretrained.stage})")
