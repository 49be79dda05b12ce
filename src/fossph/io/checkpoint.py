"""Restart checkpoints: one atomic ``.npz`` file, no pickle.

A checkpoint holds named numpy arrays and scalars plus an entry ``meta``: a
JSON string recording the format version, the fossph version, which entries
were scalars (Python ``int``/``float``/``bool``/``str`` load back as that
type, numpy scalars as numpy scalars of the same dtype)
and an optional user dictionary (``meta=`` argument).  Arrays round-trip
bit-identically (dtype, shape and every bit, NaN payloads and ``-0.0``
included).
"""

from __future__ import annotations

import json
import os
import re
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from fossph._version import __version__
from fossph.errors import InputError
from fossph.io.atomic import atomic_write
from fossph.io.tables import _to_json

__all__ = ["save_checkpoint", "load_checkpoint"]

FORMAT = "fossph-checkpoint"
VERSION = 1
_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_RESERVED = frozenset({"meta", "file", "allow_pickle", "args", "kwds"})
_SCALAR_TYPES = {"bool": bool, "int": int, "float": float, "str": str}


def save_checkpoint(
    path: str | os.PathLike[str],
    *,
    meta: dict[str, Any] | None = None,
    **data: Any,
) -> Path:
    """Write ``data`` (arrays and scalars) to ``path`` atomically; returns the path.

    Values may be numpy arrays of a non-object dtype, numpy scalars, or Python
    ``bool``/``int``/``float``/``str`` (each loads back as the same type; a
    Python ``int`` must fit in int64); lists are converted with
    ``np.asarray``.  ``meta`` is an optional JSON-serialisable dict (NaN/inf
    refused) returned by :func:`load_checkpoint` under the key ``"meta"``.
    The file is a plain ``.npz`` whatever its extension.
    """
    p = Path(path)
    scalars: dict[str, str] = {}
    arrays: dict[str, np.ndarray] = {}
    for key, value in data.items():
        if not _KEY_RE.fullmatch(key) or key in _RESERVED:
            raise InputError(f"checkpoint entry name {key!r} is not allowed")
        if isinstance(value, np.generic):
            scalars[key] = "numpy"
            arr = np.asarray(value)
        elif isinstance(value, (bool, int, float, str)):
            kind = next(k for k, t in _SCALAR_TYPES.items() if isinstance(value, t))
            scalars[key] = kind
            arr = np.asarray(_SCALAR_TYPES[kind](value))
        elif value is None:
            raise InputError(f"checkpoint entry {key!r} is None; omit it instead")
        else:
            arr = np.asarray(value)
        if arr.dtype.kind in "OV" or arr.dtype.hasobject:
            raise InputError(
                f"checkpoint entry {key!r} has dtype {arr.dtype}, which cannot be stored without pickle"
            )
        arrays[key] = arr
    info = {
        "format": FORMAT,
        "version": VERSION,
        "fossph_version": __version__,
        "scalars": scalars,
        "user": _to_json(meta if meta is not None else {}, "meta"),
    }
    if not isinstance(info["user"], dict):
        raise InputError("checkpoint meta must be a dict")
    meta_str = json.dumps(info, allow_nan=False, sort_keys=True)
    entries: dict[str, Any] = {"meta": np.array(meta_str), **arrays}  # no entry is named allow_pickle
    with atomic_write(p, "wb") as fh:
        np.savez(fh, **entries)
    return p


def load_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Returns a dict of the saved entries (arrays as arrays, Python scalars as
    their original type) plus ``"meta"``: the user meta dict (``{}`` if none).
    A missing, truncated or foreign file raises :class:`InputError` naming it.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"checkpoint {p} does not exist")
    try:
        with open(p, "rb") as fh:
            z = np.load(fh, allow_pickle=False)
            if not hasattr(z, "files"):
                raise ValueError("not an .npz archive")
            with z:
                contents = {k: z[k] for k in z.files}
        info = json.loads(str(contents.pop("meta")[()]))
        if not isinstance(info, dict) or info.get("format") != FORMAT:
            raise ValueError("not a fossph checkpoint")
        if not isinstance(info.get("version"), int) or info["version"] > VERSION:
            raise ValueError(
                f"checkpoint format version {info.get('version')!r} is newer than this fossph "
                f"supports ({VERSION})"
            )
        scalars = info.get("scalars", {})
        out: dict[str, Any] = {}
        for key, arr in contents.items():
            kind = scalars.get(key)
            if kind in _SCALAR_TYPES:
                out[key] = _SCALAR_TYPES[kind](arr[()])
            elif kind == "numpy":
                out[key] = arr[()]
            else:
                out[key] = arr
        out["meta"] = info.get("user", {})
    except InputError:
        raise
    except (OSError, EOFError, ValueError, KeyError, TypeError, AttributeError, zlib.error, zipfile.BadZipFile) as exc:
        raise InputError(f"checkpoint {p} is corrupt or not a fossph checkpoint: {exc}") from None
    return out
