"""Editing a case before it is validated: ``--set KEY=VALUE`` / ``--unset KEY``, and writing it back as TOML.

:func:`apply_overrides` applies the edits to a copy of the parsed case dictionary (a value is read
as TOML, else taken as a string; ``~KEY``, the form of ``--unset``, removes a key);
:func:`reconcile` then makes the edited case consistent where an edit implies it, and
:func:`dump_toml` writes the effective case, which a run stores as ``case.toml``. Validation of
the result is :class:`fossph.app.case.CaseFile`'s.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Iterable, Sequence
from typing import Any

from ..errors import InputError
from .schema import KEY_RE, dotted, is_number

__all__ = ["UNSET", "parse_override", "apply_overrides", "override_text", "reconcile", "toml_key", "toml_value",
           "dump_toml"]

#: prefix of an override that removes a key (``--unset exact`` is stored as ``"~exact"``)
UNSET = "~"


def parse_override(text: str) -> tuple[list[str], Any]:
    """``"domain.n=41"`` -> (["domain", "n"], 41). The value is read as TOML, else taken as a string."""
    if "=" not in text:
        raise InputError(f"--set {text!r}: expected KEY=VALUE, e.g. --set domain.n=41")
    key, raw = text.split("=", 1)
    parts = key.strip().split(".")
    if not all(KEY_RE.fullmatch(p) for p in parts):
        raise InputError(f"--set {text!r}: {key.strip()!r} is not a dotted key such as time.end")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return parts, value


def apply_overrides(data: dict, overrides: Iterable[str]) -> dict:
    """A deep copy of ``data`` with each ``KEY=VALUE`` of ``overrides`` applied (``~KEY`` removes KEY).

    Setting ``domain.n`` removes ``domain.spacing`` and the other way round (they are alternatives).
    """
    out = json.loads(json.dumps(data))
    for text in overrides:
        if text.startswith(UNSET):
            key = text[len(UNSET):].strip()
            parts = key.split(".")
            if not all(KEY_RE.fullmatch(p) for p in parts):
                raise InputError(f"--unset {key!r}: not a dotted key such as exact or time.dt")
            node = out
            for depth, part in enumerate(parts[:-1]):
                node = node.get(part) if isinstance(node, dict) else None
                if not isinstance(node, dict):
                    raise InputError(f"--unset {key}: the case has no table {'.'.join(parts[:depth + 1])}")
            if not isinstance(node, dict) or parts[-1] not in node:
                raise InputError(f"--unset {key}: the case has no such key")
            del node[parts[-1]]
            continue
        parts, value = parse_override(text)
        node = out
        for depth, key in enumerate(parts[:-1]):
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise InputError(f"--set {text!r}: {'.'.join(parts[:depth + 1])} is not a table")
        node[parts[-1]] = value
        if parts[:1] == ["domain"] and len(parts) == 2 and parts[1] in ("n", "spacing"):
            node.pop("spacing" if parts[1] == "n" else "n", None)  # the one given replaces the other
    return out


def override_text(overrides: Sequence[str]) -> str:
    """The edits as command-line options: ``--set time.end=1 --unset exact``."""
    return " ".join(f"--unset {o[len(UNSET):]}" if o.startswith(UNSET) else f"--set {o}" for o in overrides)


def reconcile(data: dict, overrides: Sequence[str]) -> list[str]:
    """Make an edited case consistent where the edit implies it; returns notes saying what changed.

    A new ``time.end`` (without a new ``time.output``) drops the output times beyond it.
    """
    notes: list[str] = []
    keys = {o[len(UNSET):] if o.startswith(UNSET) else o.split("=", 1)[0].strip() for o in overrides}
    time = data.get("time")
    if "time.end" in keys and "time.output" not in keys and isinstance(time, dict):
        end, out = time.get("end"), time.get("output")
        if is_number(end) and isinstance(out, list) and all(is_number(v) for v in out):
            tol = 1e-12 * abs(end)
            kept = [v for v in out if v <= end + tol]
            if len(kept) < len(out):
                dropped = [v for v in out if v > end + tol]
                time["output"] = kept
                notes.append(f"time.output: {len(dropped)} output time(s) beyond time.end = {end:g} dropped "
                             f"({', '.join(f'{v:g}' for v in dropped[:6])}{', ...' if len(dropped) > 6 else ''})")
    return notes


def toml_key(key: str) -> str:
    """A TOML key: bare where it can be, else quoted."""
    return key if re.fullmatch(r"[A-Za-z0-9_\-]+", key) else json.dumps(key, ensure_ascii=False)


def toml_value(v: Any) -> str:
    """A TOML value (inline tables for dictionaries); refuses what TOML cannot hold."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return ("-inf" if v < 0 else "inf") if math.isinf(v) else "nan"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(data: dict, header: str = "") -> str:
    """TOML text for a case dictionary (tables, arrays, numbers, strings, booleans)."""
    lines = [f"# {line}" for line in header.splitlines()]

    def emit(path: str, table: dict) -> None:
        plain = {k: v for k, v in table.items() if not isinstance(v, dict)}
        subs = {k: v for k, v in table.items() if isinstance(v, dict)}
        if path and (plain or not subs):
            lines.append(f"\n[{path}]")
        for k, v in plain.items():
            lines.append(f"{toml_key(k)} = {toml_value(v)}")
        for k, v in subs.items():
            emit(dotted(path, toml_key(k)), v)

    emit("", data)
    return "\n".join(lines).lstrip("\n") + "\n"
