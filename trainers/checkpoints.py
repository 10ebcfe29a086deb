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
import os
import sys
from pathlib import Path
from typing import Any

import torch

from simcore.atomic import atomic_write_bytes
from trainers.algorithms import Pretrained
from trainers.model_spec import ModelSpec
from trainers.models import ActorCritic
from trainers.runfolder import RunError, final_model_path, latest_checkpoint_path, previous_checkpoint_path


def atomic_torch_save(obj: Any, path: Path) -> None:
    """``torch.save(obj)`` to ``path`` atomically."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    atomic_write_bytes(path, buffer.getvalue())


def load_checkpoint(path: Path) -> dict[str, Any]:
    """A training checkpoint (or model file) as stored; an unreadable file (truncated,
    corrupt, not a torch file) is a :class:`RunError` naming it."""
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise RunError(f"{str(path)!r} does not exist") from None
    except Exception as error:  # torch raises RuntimeError, EOFError, UnpicklingError, ... on bad files
        raise RunError(
            f"{str(path)!r} is not a readable checkpoint or model file (truncated or corrupt?): "
            f"{type(error).__name__}: {str(error).splitlines()[0] if str(error) else ''}"
        ) from None
    if not isinstance(payload, dict):
        raise RunError(f"{str(path)!r} does not hold a checkpoint or model (got {type(payload).__name__})")
    return payload


def save_training_checkpoint(state: dict[str, Any], phase_dir: Path) -> None:
    """Write ``state`` as the phase's ``latest.pt``, keeping the one before as ``previous.pt``
    (a kill at any moment leaves at least one complete checkpoint)."""
    latest = latest_checkpoint_path(phase_dir)
    if latest.is_file():
        os.replace(latest, previous_checkpoint_path(phase_dir))
    atomic_torch_save(state, latest)


def load_training_checkpoint(phase_dir: Path) -> dict[str, Any] | None:
    """The newest readable of the phase's ``latest.pt`` and ``previous.pt`` (None if neither
    exists). An unreadable ``latest.pt`` is set aside as ``latest.pt.corrupt`` with a message
    naming it, and the older one is used; none readable is a :class:`RunError`."""
    latest, previous = latest_checkpoint_path(phase_dir), previous_checkpoint_path(phase_dir)
    problems = []
    for path in (latest, previous):
        if not path.is_file():
            continue
        try:
            state = load_checkpoint(path)
            for key in ("iteration", "model", "optimizer", "collector", "rng", "counters"):
                if key not in state:
                    raise RunError(f"{str(path)!r} is not a training checkpoint (no {key!r})")
        except RunError as error:
            problems.append(str(error))
            if path == latest:
                os.replace(latest, latest.with_name(latest.name + ".corrupt"))
                print(f"{error}; set aside as {latest.name}.corrupt, resuming from the checkpoint before it",
                      file=sys.stderr)
            continue
        return state
    if problems:
        raise RunError(f"no readable checkpoint in {str(phase_dir)!r}: " + "; ".join(problems))
    return None


def model_payload(model: ActorCritic, meta: dict[str, Any]) -> dict[str, Any]:
    """What a model file holds: the spec, the state dict and ``meta``."""
    return {"spec": model.spec.to_dict(), "state": model.state_dict(), **meta}


def load_model_file(path: Path) -> tuple[ActorCritic, dict[str, Any]]:
    """The model stored by :func:`model_payload` (in eval mode) and its metadata."""
    if not path.is_file():
        raise RunError(f"model file {str(path)!r} does not exist")
    payload = load_checkpoint(path)
    try:
        model = ActorCritic(ModelSpec.from_dict(payload["spec"]))
        model.load_state_dict(payload["state"])
    except (KeyError, TypeError, ValueError, RuntimeError) as error:
        raise RunError(f"{str(path)!r} is not a model file of this project: {type(error).__name__}: {error}") from None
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
