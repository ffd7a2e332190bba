"""Loading and saving checkpoints in the released layout
``{"epoch", "model", "optimizer", "lr_scheduler"}``."""
from __future__ import annotations

import dataclasses
import logging
import pickle
import pickletools
import re
import warnings
from collections import OrderedDict
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

import torch

from dmvsnet.errors import FormatError, PathLike
from dmvsnet.io.atomic import atomic_path
from dmvsnet.model.network import DMVSNet
from dmvsnet.model.options import ModelOptions
from dmvsnet.model.variants import VARIANT_SPECS, variant_of
from dmvsnet.weights import checkpoint_or_shipped

logger = logging.getLogger(__name__)


# torch names the class its safe loader blocked as "GLOBAL module.Name was not an allowed global"
_BLOCKED_GLOBAL = re.compile(r"GLOBAL (\S+) was not an allowed global")
_NEVER_RUNS_CODE = "this program never runs code from a checkpoint"


def _pickle_globals(path: PathLike) -> Optional[List[str]]:
    """The classes and functions a raw pickle file names (empty: plain values only), read opcode by
    opcode so that nothing is unpickled; None when the file is not one whole pickle stream."""
    names: List[str] = []
    strings: List[str] = []  # the last string arguments: STACK_GLOBAL's module and name
    try:
        with open(path, "rb") as f:
            for op, arg, _ in pickletools.genops(f):
                if op.name == "GLOBAL":
                    names.append(str(arg).replace(" ", "."))
                elif op.name == "STACK_GLOBAL":
                    names.append(".".join(strings[-2:]))
                elif isinstance(arg, str):
                    strings = (strings + [arg])[-2:]
                if op.name == "STOP":
                    return names
    except Exception:  # garbage bytes: any failure of the opcode reader means "not a pickle"
        return None
    return None  # the stream ends before its STOP


def _refusal(path: PathLike, error: pickle.UnpicklingError) -> FormatError:
    """The error for a file torch's safe (``weights_only``) loader refused."""
    blocked = _BLOCKED_GLOBAL.findall(str(error))
    if not blocked:
        names = _pickle_globals(path)
        if names is None:  # garbage, not a pickle at all
            return FormatError(path, "not a readable PyTorch checkpoint (neither a file torch.save wrote "
                                     "nor a pickle)")
        if not names:
            return FormatError(path, "a plain Python pickle, not a PyTorch checkpoint (torch.save writes "
                                     "one); refused: PyTorch's safe loader reads only those, and "
                                     f"{_NEVER_RUNS_CODE}")
        blocked = names
    shown = ", ".join(dict.fromkeys(blocked))
    # torch's own message advises loading with weights_only=False, which would run the file's code
    return FormatError(path, f"refused as unsafe: it holds objects other than tensors and plain containers "
                             f"({shown}), and loading those could run code from the file; {_NEVER_RUNS_CODE}")


def read_checkpoint(path: PathLike) -> Dict[str, Any]:
    """Read a checkpoint file (tensors only; no code is executed). Always a dict."""
    p = Path(path)
    if p.is_dir():
        raise FormatError(path, "is a folder, not a checkpoint file")
    if p.is_file() and p.stat().st_size == 0:
        raise FormatError(path, "empty file, not a checkpoint")
    try:
        with warnings.catch_warnings():
            # a raw pickle makes torch warn about its protocol before refusing it: the refusal below is
            # the one message the user needs
            warnings.filterwarnings("ignore", message="Detected pickle protocol", category=UserWarning)
            ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise FormatError(path, "checkpoint not found") from None
    except pickle.UnpicklingError as e:
        raise _refusal(path, e) from None
    except Exception as e:  # any other failure of the reader on foreign bytes (IndexError, KeyError, ...)
        raise FormatError(path, "not a readable PyTorch checkpoint (reading it failed with "
                                f"{type(e).__name__})") from None
    if not isinstance(ckpt, Mapping):
        raise FormatError(path, f"checkpoint holds a {type(ckpt).__name__}, expected a dict")
    return dict(ckpt)


def extract_state_dict(ckpt: Mapping[str, Any],
                       path: PathLike = "<checkpoint>") -> "OrderedDict[str, torch.Tensor]":
    """The model weights of a checkpoint: its ``model`` (or ``state_dict``) entry, or the dict itself;
    a DataParallel/DDP ``module.`` prefix is removed."""
    sd = ckpt
    for key in ("model", "state_dict"):
        if key in ckpt and isinstance(ckpt[key], Mapping):
            sd = ckpt[key]
            break
    out = OrderedDict()
    for k, v in sd.items():
        if not isinstance(v, torch.Tensor):
            raise FormatError(path, f"entry {k!r} is not a tensor: is this a model checkpoint?")
        if "attn_mask" in k:  # buffers some released variants store; not weights
            continue
        out[k[len("module."):] if k.startswith("module.") else k] = v
    if not out:
        raise FormatError(path, "checkpoint holds no weights")
    return out


def check_compatible(model: torch.nn.Module, state_dict: Mapping[str, torch.Tensor], path: PathLike,
                     limit: int = 8) -> None:
    """Raise a FormatError listing the keys that differ (missing, unexpected, or of another shape), or
    naming weights that are not finite."""
    expected = model.state_dict()
    missing = [k for k in expected if k not in state_dict]
    unexpected = [k for k in state_dict if k not in expected]
    shapes = [f"{k} {tuple(state_dict[k].shape)} vs {tuple(v.shape)}" for k, v in expected.items()
              if k in state_dict and tuple(state_dict[k].shape) != tuple(v.shape)]
    if not (missing or unexpected or shapes):
        bad = [k for k, v in state_dict.items() if v.is_floating_point() and not torch.isfinite(v).all()]
        if bad:  # NaN weights would give NaN depth maps far from here, without naming the file
            raise FormatError(path, f"{len(bad)} weight tensor(s) hold NaN or inf values, e.g. {bad[0]}")
        return
    parts = []
    for title, items in (("missing", missing), ("unexpected", unexpected), ("wrong shape", shapes)):
        if items:
            more = f" (+{len(items) - limit} more)" if len(items) > limit else ""
            parts.append(f"{len(items)} {title}: {', '.join(items[:limit])}{more}")
    raise FormatError(path, "checkpoint does not match this network architecture: " + "; ".join(parts))


def save_checkpoint(path: PathLike, model: torch.nn.Module, epoch: int, optimizer=None, lr_scheduler=None,
                    extra: Optional[Dict[str, Any]] = None) -> None:
    """Write a checkpoint in the released layout atomically."""
    state = {"epoch": epoch, "model": model.state_dict()}
    if optimizer is not None:
        state["optimizer"] = optimizer.state_dict()
    if lr_scheduler is not None:
        state["lr_scheduler"] = lr_scheduler.state_dict()
    if extra:
        state.update(extra)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def describe_state_dict(sd: Mapping[str, torch.Tensor]) -> Tuple[int, Dict[str, Any]]:
    """Parameter count (excluding BN running statistics) and the settings the weights imply."""
    params = sum(v.numel() for k, v in sd.items()
                 if not k.endswith(("running_mean", "running_var", "num_batches_tracked")))
    stages = sorted({int(k.split(".")[1]) for k in sd if k.startswith("cost_regularization.")})
    info: Dict[str, Any] = {"stages": len(stages)}
    w = sd.get("feature.conv0.0.conv.weight")
    if w is not None:
        info["base_channels"] = int(w.shape[0])
    info["dual_branch"] = any(".cosR_huge." in k for k in sd)
    info["cascade_dual_depth"] = any(k.startswith("cost_regularization_refine.") for k in sd)
    prob = sd.get("cost_regularization.0.cosR_small.prob.weight")
    if prob is not None:
        info["depths_per_branch"] = int(prob.shape[0])
        info["groups"] = int(sd["cost_regularization.0.cosR_small.conv0.conv.weight"].shape[1])
    out1 = sd.get("feature.out1.weight")
    if out1 is not None and w is not None:
        info["doubled_features"] = int(out1.shape[0]) == 8 * int(w.shape[0])
    return params, info


def infer_options(state_dict: Mapping[str, torch.Tensor], base: Optional[ModelOptions] = None,
                  variant: Optional[str] = None, path: PathLike = "<checkpoint>") -> ModelOptions:
    """The options of the network that ``state_dict`` belongs to, from its keys and shapes.

    The architecture (variant, base channels, groups) comes from the weights; depth sampling settings
    from ``base`` (default: the DTU preset). Weights cannot tell ``full`` from ``no-geometry-loss``
    (same network, other loss): ``variant``, e.g. a checkpoint's stored name, picks between variants
    that share the architecture and is rejected if the weights contradict it.
    """
    _, info = describe_state_dict(state_dict)
    if info["stages"] != 3 or "depths_per_branch" not in info or "base_channels" not in info:
        raise FormatError(path, "not a DMVSNet checkpoint: no 3-stage cost regularisation / feature weights")
    if info["depths_per_branch"] not in (1, 2):
        raise FormatError(path, f"{info['depths_per_branch']} depths per branch: no variant has that")
    dual_depth = info["depths_per_branch"] == 2
    try:
        name = variant_of(dual_depth, info["dual_branch"], info["cascade_dual_depth"])
    except ValueError as e:
        raise FormatError(path, f"weights match no DMVSNet variant: {e}") from None
    if variant is not None and variant != name:
        spec, found = VARIANT_SPECS.get(variant), VARIANT_SPECS[name]
        if spec is None or (spec.dual_depth, spec.dual_branch, spec.cascade) != (
                found.dual_depth, found.dual_branch, found.cascade):
            raise FormatError(path, f"checkpoint says variant {variant!r} but its weights are a {name!r} "
                                    "network")
        name = variant
    base = base or ModelOptions.dtu()
    return base.with_(variant=name, base_channels=info["base_channels"], groups=info["groups"])


def options_from_checkpoint(ckpt: Mapping[str, Any], path: PathLike = "<checkpoint>",
                            base: Optional[ModelOptions] = None) -> ModelOptions:
    """Network options for a checkpoint: the stored ``options`` (written by ``dmvsnet train``) unless
    ``base`` is given; the architecture is always inferred from (and checked against) the weights."""
    stored = ckpt.get("options")
    if base is None and isinstance(stored, Mapping):
        try:
            fields = {f.name for f in dataclasses.fields(ModelOptions)}
            base = ModelOptions(**{k: tuple(v) if isinstance(v, list) else v for k, v in stored.items()
                                   if k in fields})
        except (TypeError, ValueError) as e:
            raise FormatError(path, f"stored options are invalid: {e}") from None
    variant = ckpt.get("variant") if isinstance(ckpt.get("variant"), str) else None
    return infer_options(extract_state_dict(ckpt, path), base, variant, path)


def load_network(path: Optional[PathLike] = None, options: Optional[ModelOptions] = None, *,
               prefer_stored: bool = False, selection: Optional[str] = None,
               ckpt: Optional[Mapping[str, Any]] = None) -> Tuple[DMVSNet, Dict[str, Any]]:
    """The one loader: checkpoint -> network. A :class:`~dmvsnet.model.network.DMVSNet` of whichever
    variant the checkpoint ``path`` holds (None: the shipped weights), its weights loaded with strict
    key and shape checks; its ``options`` say how it samples depth.

    Depth sampling comes from ``options``, else from the options the checkpoint stores (written by
    ``dmvsnet train``), else the DTU defaults; with ``prefer_stored`` the stored ones win over
    ``options`` where the checkpoint has them. The architecture always comes from the weights.
    ``selection`` overrides the final-depth selection; ``ckpt``: the checkpoint, if already read.

    Returns:
        ``(network, checkpoint)``: the network in training mode on the CPU, and the checkpoint's dict.
    Raises:
        FormatError: the file is missing, unreadable, unsafe, or its weights match no variant.
    """
    path = checkpoint_or_shipped(path)
    ckpt = read_checkpoint(path) if ckpt is None else ckpt
    if prefer_stored and isinstance(ckpt.get("options"), Mapping):
        options = None
    opts = options_from_checkpoint(ckpt, path, options)
    if selection is not None:
        opts = opts.with_(selection=selection)
    model = DMVSNet(opts)
    sd = extract_state_dict(ckpt, path)
    check_compatible(model, sd, path)
    model.load_state_dict(sd, strict=True)
    return model, ckpt


__all__ = ["read_checkpoint", "extract_state_dict", "check_compatible", "save_checkpoint",
           "describe_state_dict", "infer_options", "options_from_checkpoint", "load_network"]
