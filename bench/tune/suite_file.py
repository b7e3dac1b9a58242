"""``tuned.toml``: the tuned parameters as a suite ``trajbench run --suite tuned.toml`` runs.

It holds every test instance with all its resolved parameters (``[[instance]]``: the file is
reproducible without the suite or the generator it came from), one ``[[case]]`` per study with
the method's default spec and its tuned spec on the study's test instances and backend, and a
``[tuning]`` table (the split, the budget, per study the tuned values and the tuning's cost),
which a run of the suite records in run.json as ``tuning`` (the report's default and tuned
rows come from it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


def toml_value(v: Any) -> str:
    """One TOML value (inline tables for dicts; None has no TOML form: callers drop it)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v if x is not None) + "]"
    if isinstance(v, dict):
        inner = ", ".join(f"{_key(k)} = {toml_value(x)}" for k, x in v.items() if x is not None)
        return "{ " + inner + " }" if inner else "{}"
    raise TypeError(f"no TOML form for {v!r}")


def _key(k: str) -> str:
    bare = k.replace("_", "").replace("-", "").isalnum() and k.isascii()
    return k if bare else json.dumps(k)


def _table(values: dict) -> list[str]:
    return [f"{_key(k)} = {toml_value(v)}" for k, v in values.items() if v is not None]


def write_tuned_suite(
    path: Path,
    name: str,
    family: str,
    instances: dict[str, dict],
    cases: list[dict],
    tuning: dict,
    studies: list[dict],
    repeat: int = 1,
    timeout: float | None = None,
) -> Path:
    """Write ``path``; ``cases``: dicts of instances, methods, backends, settings."""
    lines = [
        f"# {name}: written by trajbench tune; run it with trajbench run --suite {path.name}",
        f"# {tuning.get('label', '')}",
        f"name = {toml_value(name)}",
        f"repeat = {repeat}",
    ]
    if timeout is not None:
        lines.append(f"timeout = {toml_value(float(timeout))}")
    lines += ["", "[tuning]", *_table(tuning)]
    for st in studies:
        lines += ["", "[[tuning.studies]]", *_table(st)]
    for nm, params in instances.items():
        lines += ["", "[[instance]]", f"family = {toml_value(family)}", f"name = {toml_value(nm)}"]
        lines += _table({k: v for k, v in params.items() if k not in ("family", "name")})
    for c in cases:
        lines += ["", "[[case]]", f"family = {toml_value(family)}", *_table(c)]
    path.write_text("\n".join(lines) + "\n")
    return path
