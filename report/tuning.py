"""Default and tuned rows of a run of a tuned suite (bench/tune/): what run.json's ``tuning``
(the ``[tuning]`` table of tuned.toml) names, read against the run's rows.

Per study (a method on a backend × settings, tuned over its training instances) and test
instance: the default spec's row and the tuned spec's row, the median over repeats of the
family's primary metric, ``meets_task`` and ``solve_time_s``. A study whose defaults won (or
that had nothing to tune, or no admissible trial) has one spec: its tuned row is its default
row. Reads run.json and the family's rows only (pandas), like the rest of report/.
"""

from __future__ import annotations

import math

import pandas as pd


def _case(df: pd.DataFrame, inst: str, label: str, backend: str, settings: str) -> dict:
    sel = df[
        (df["instance"] == inst)
        & (df["method"] == label)
        & (df["backend"] == backend)
        & (df["settings"] == settings)
    ]
    if sel.empty:
        return {"value": math.nan, "meets_task": False, "solve_time_s": math.nan, "found": False}
    return {"value": float(pd.to_numeric(sel["_primary"], errors="coerce").median()),
            "meets_task": bool(sel["meets_task"].astype(str).eq("True").all()),
            "solve_time_s": float(pd.to_numeric(sel["solve_time_s"], errors="coerce").median()),
            "found": True}  # fmt: skip


def tuned_rows(tuning: dict, df: pd.DataFrame) -> pd.DataFrame:
    """One row per study × test instance: method, backend, settings, instance, the default and
    tuned labels, values, verdicts and solve times, and the tuned parameters."""
    primary = tuning["primary"]
    df = df.assign(_primary=df[primary] if primary in df else math.nan)
    out = []
    for st in tuning.get("studies", []):
        for inst in st.get("evaluated_on", []):
            d = _case(df, inst, st["default"], st["backend"], st["settings"])
            t = _case(df, inst, st["tuned"], st["backend"], st["settings"])
            out.append(
                {
                    "method": st["method"],
                    "backend": st["backend"],
                    "settings": st["settings"],
                    "instance": inst,
                    "default": st["default"],
                    "tuned": st["tuned"],
                    "won": st.get("won", ""),
                    "params": st.get("params", {}),
                    "trials": st.get("trials", 0),
                    "budget": st.get("budget", 0),
                    "admissible_trials": st.get("admissible", 0),
                    "tuning_wall_s": st.get("case_wall_time_s", 0.0),
                    "trained_on": len(st.get("instances", [])),
                    "default_value": d["value"],
                    "tuned_value": t["value"],
                    "default_meets_task": d["meets_task"],
                    "tuned_meets_task": t["meets_task"],
                    "default_time_s": d["solve_time_s"],
                    "tuned_time_s": t["solve_time_s"],
                }
            )
    return pd.DataFrame(out)


def method_summary(rows: pd.DataFrame, direction: str) -> pd.DataFrame:
    """Per method: the medians of the default and tuned values over the test instances, the
    instances where tuning helped or hurt, both verdict rates and median times, the budget and
    the tuning's cost (studies summed)."""
    sign = 1.0 if direction == "higher" else -1.0
    out = []
    for (m, b), g in rows.groupby(["method", "backend"], sort=False):
        diff = sign * (g["tuned_value"] - g["default_value"])
        studies = g.drop_duplicates("tuned") if g["trained_on"].max() > 1 else g
        out.append(
            {
                "method": m,
                "backend": b,
                "instances": len(g),
                "default_median": g["default_value"].median(),
                "tuned_median": g["tuned_value"].median(),
                "better": int((diff > 0).sum()),
                "worse": int((diff < 0).sum()),
                "default_meets_task": g["default_meets_task"].mean(),
                "tuned_meets_task": g["tuned_meets_task"].mean(),
                "default_time_s": g["default_time_s"].median(),
                "tuned_time_s": g["tuned_time_s"].median(),
                "budget": int(g["budget"].max()),
                "trials": int(studies["trials"].sum()),
                "tuning_wall_s": float(studies["tuning_wall_s"].sum()),
                "won": ", ".join(sorted(set(g["won"]))),
                "params": g["params"].iloc[0] if g["trained_on"].max() > 1 else "per instance",
            }
        )
    return pd.DataFrame(out)
