"""A learned leaf value of the beam search on disk: the folder ``nonmyopic:value=PATH`` loads.

``PATH/value.json`` (or ``PATH`` itself, a ``.json`` file) holds the MLP of ``commaware.LeafValue``
(``planning::value`` in the Rust core: the features are ``commaware.LEAF_FEATURES``)::

    {"format": "commaware-leaf-value", "version": 1, "features": [...LEAF_FEATURES],
     "layers": [{"weight": [[...], ...], "bias": [...]}, ...],
     "feature_mean": [...], "feature_std": [...], "out_scale": s, "out_offset": c,
     "made_by": {"command": ..., "config": ..., "iteration": ..., ...}}

The search adds ``V = out_offset + out_scale * mlp((f - feature_mean) / feature_std)`` to each final path's summed
objective. JSON floats round-trip exactly (Python writes ``repr``), so the weights that were fitted are the ones
evaluated. ``made_by`` records how the file was made (``train.exit`` writes it).
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import commaware
import numpy as np

__all__ = ["FORMAT", "VALUE_FILE", "load_value", "read_value", "value_path", "write_value"]

#: The ``format`` entry of a value file.
FORMAT = "commaware-leaf-value"

#: The file name inside a value folder.
VALUE_FILE = "value.json"


def value_path(path: str | Path, name: str = "value") -> Path:
    """The value file of ``path`` (a folder with ``value.json``, or the file); a ValueError naming ``name`` if
    there is none."""
    p = Path(path)
    file = p / VALUE_FILE if p.is_dir() else p
    if not file.is_file():
        raise ValueError(f"invalid {name}: no leaf-value file at {path} (expected a folder with {VALUE_FILE})")
    return file


def read_value(path: str | Path, name: str = "value") -> dict[str, Any]:
    """The parsed value file of ``path`` (checked for its format and feature names), as a dict."""
    file = value_path(path, name)
    try:
        data = json.loads(file.read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"invalid {name}: {file} is not a JSON leaf-value file ({e})") from None
    if not isinstance(data, Mapping) or data.get("format") != FORMAT:
        raise ValueError(f"invalid {name}: {file} is not a leaf-value file (its 'format' is not {FORMAT!r})")
    if list(data.get("features", [])) != list(commaware.LEAF_FEATURES):
        raise ValueError(
            f"invalid {name}: {file} has the features {data.get('features')}, this build "
            f"{list(commaware.LEAF_FEATURES)}"
        )
    missing = sorted({"layers", "feature_mean", "feature_std", "out_scale", "out_offset"} - set(data))
    if missing:
        raise ValueError(f"invalid {name}: {file} lacks {', '.join(missing)}")
    return dict(data)


def load_value(path: str | Path, name: str = "value") -> commaware.LeafValue:
    """The ``commaware.LeafValue`` of ``path``.

    Raises:
        ValueError: naming ``name``: no file, not a leaf-value file, wrong shapes or non-finite numbers (the Rust
            core's message says which layer).
    """
    data = read_value(path, name)
    try:
        layers = data["layers"]
        weights = [np.asarray(layer["weight"], dtype=np.float64) for layer in layers]
        biases = [np.asarray(layer["bias"], dtype=np.float64) for layer in layers]
        for i, w in enumerate(weights):
            if w.ndim != 2:
                raise ValueError(f"layers[{i}].weight must be a matrix, got shape {w.shape}")
        return commaware.LeafValue(
            weights,
            biases,
            np.asarray(data["feature_mean"], dtype=np.float64),
            np.asarray(data["feature_std"], dtype=np.float64),
            float(data["out_scale"]),
            float(data["out_offset"]),
        )
    except (ValueError, TypeError, KeyError) as e:
        raise ValueError(f"invalid {name}: {value_path(path, name)}: {e}") from None


def write_value(
    folder: str | Path,
    weights: Sequence[np.ndarray],
    biases: Sequence[np.ndarray],
    feature_mean: np.ndarray,
    feature_std: np.ndarray,
    out_scale: float,
    out_offset: float,
    made_by: Mapping[str, Any],
) -> Path:
    """Writes ``folder/value.json`` atomically (temporary file + rename) and returns its path; the value is
    checked by loading it first."""
    data = {
        "format": FORMAT,
        "version": 1,
        "features": list(commaware.LEAF_FEATURES),
        "layers": [
            {"weight": np.asarray(w, dtype=np.float64).tolist(), "bias": np.asarray(b, dtype=np.float64).tolist()}
            for w, b in zip(weights, biases, strict=True)
        ],
        "feature_mean": np.asarray(feature_mean, dtype=np.float64).tolist(),
        "feature_std": np.asarray(feature_std, dtype=np.float64).tolist(),
        "out_scale": float(out_scale),
        "out_offset": float(out_offset),
        "made_by": dict(made_by),
    }
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".value.", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=1, allow_nan=False)
    out = folder / VALUE_FILE
    try:
        load_value(tmp)
    except ValueError:
        os.unlink(tmp)
        raise
    os.replace(tmp, out)
    return out
