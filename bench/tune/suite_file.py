"""``tuned.toml``: the tuned parameters as a suite ``trajbench run --suite tuned.toml`` runs.

It holds every test instance with all its resolved parameters (``[[instance]]``: the file is
reproducible without the suite or the generator it came from), one ``[[case]]`` per study with
the method's default spec and its tuned spec on the study's test instances and backend, and a
``[tuning]`` table (the split, the budget, per study the tuned values and the tuning's cost),
which a run of the suite records in run.json as ``tuning`` (the report's default and tuned
rows come from it).
"""

from __future__ import annotations

from pathlib import Path

from bench.generate import toml_key as _key
from bench.generate import toml_value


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
