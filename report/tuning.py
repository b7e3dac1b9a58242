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
                "params": g["params"].iloc[0]
                if g["trained_on"].max() > 1 or len(g) == 1
                else "per instance",
            }
        )
    return pd.DataFrame(out)


# ---------------------------------------------------------------- the report's tuning parts


def _num(v, digits: int = 4) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "–"
    return "–" if not math.isfinite(x) else f"{x:.{digits}g}"


def _share(v) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "–"
    return "–" if not math.isfinite(x) else f"{100 * x:.0f} %"


def _values(params) -> str:
    if not isinstance(params, dict) or not params:
        return "defaults" if not isinstance(params, str) else params
    return ", ".join(f"{k}={_num(v) if isinstance(v, float) else v}" for k, v in params.items())


def reached_at(log: list[dict], direction: str, tol: tuple[float, float]) -> int | None:
    """The first trial after which the best admissible value so far lies within ``tol``
    ((rel, abs), the primary metric's) of the study's final best: the trials the method
    needed (None: no admissible trial)."""
    ok = [
        (t["number"], t["value"]) for t in log if t.get("admissible") and t.get("value") is not None
    ]
    if not ok:
        return None
    best = max(v for _, v in ok) if direction == "higher" else min(v for _, v in ok)
    lim = tol[1] + tol[0] * abs(best)
    return next(n for n, v in ok if abs(v - best) <= lim)


def tuning_tables(meta: dict, fam: str, df: pd.DataFrame, caption_metric: str = "") -> list:
    """The report's tuning tables of family ``fam``: for a run of a tuned suite, the default
    and tuned rows per method on the test instances; for a study folder (``kind = "tune"``),
    what the tuning cost and how soon each method got there. [] when the run is neither."""
    from .doc import Table

    tu = meta.get("tuning") or meta.get("study")
    if not isinstance(tu, dict) or tu.get("family") != fam:
        return []
    primary = tu.get("primary", "")
    what = caption_metric or primary
    head = (
        f"{tu.get('label', '')}; every method, peers included, the same budget of "
        f"{tu.get('trials')} trials (trial 0 its defaults; sampler {tu.get('sampler')}, seed "
        f"{tu.get('seed')}); objective: {tu.get('objective', '')}"
    )
    if "tuning" in meta:
        rows = tuned_rows(tu, df)
        if rows.empty:
            return []
        summ = method_summary(rows, tu.get("direction", "higher"))
        body = [
            [
                f"`{r['method']}`",
                f"`{r['backend']}`",
                str(r["instances"]),
                _num(r["default_median"]),
                _num(r["tuned_median"]),
                f"{r['better']} better, {r['worse']} worse",
                f"{_share(r['default_meets_task'])} → {_share(r['tuned_meets_task'])}",
                f"{_num(r['default_time_s'], 3)} → {_num(r['tuned_time_s'], 3)}",
                f"{r['trials']} ({_num(r['tuning_wall_s'], 3)} s)",
                r["won"],
                _values(r["params"]),
            ]
            for _, r in summ.iterrows()
        ]
        return [
            Table(
                [
                    "method",
                    "backend",
                    "test instances",
                    f"default {what} (median)",
                    f"tuned {what} (median)",
                    "tuned against default (test instances)",
                    "meets task (default → tuned)",
                    "solve time s (median, default → tuned)",
                    "trials (tuning's case time)",
                    "won",
                    "tuned values",
                ],
                body,
                f"Default and tuned parameters on the test instances — {head}. Verdict "
                '`meets_task` per row; medians over the test instances; "won": default = the '
                "defaults stayed best on the training set, none = no admissible trial (the "
                "defaults kept), nothing to tune = no declared space.",
            )  # fmt: skip
        ]
    tol = (0.0, 0.0)
    rec = next((m for m in meta.get("families", {}).get(fam, {}).get("metrics", [])
                if m.get("name") == primary), {})  # fmt: skip
    if rec.get("tolerance"):
        tol = tuple(rec["tolerance"])
    body = []
    for st in tu.get("studies", []):
        log = st.get("trial_log", [])
        n_inst = len(st["instances"])
        where = st["instances"][0] if n_inst == 1 else f"{n_inst} instances"
        n = reached_at(log, tu.get("direction", "higher"), tol)
        body.append(
            [
                f"`{st['method']}`",
                where,
                str(st.get("trials", 0)),
                str(st.get("admissible", 0)),
                _num(st.get("default_value")),
                _num(st.get("value")),
                "–" if n is None else str(n),
                _num(st.get("case_wall_time_s"), 3),
                st.get("won", ""),
                _values(st.get("params")),
            ]
        )
    return [
        Table(
            [
                "method",
                "tuned on",
                "trials",
                "admissible",
                f"default {what}",
                f"best {what}",
                "trials to its best (within tolerance)",
                "case time s",
                "won",
                "values",
            ],
            body,
            f'The tuning as a benchmark — {head}. "Trials to its best": the first trial '
            f"after which the best admissible value so far lies within the tolerance of "
            f"{primary} (rel {tol[0]:g}, abs {tol[1]:g}) of the study's best; case time: the "
            "wall time of the study's cases, summed. Verdict `meets_task` (admissible).",
        )  # fmt: skip
    ]


def best_so_far(log: list[dict], direction: str) -> list[float]:
    """After each trial, the best admissible value so far (NaN before the first)."""
    out, best = [], math.nan
    for t in log:
        v = t.get("value")
        if t.get("admissible") and v is not None:
            better = (v > best) if direction == "higher" else (v < best)
            best = v if math.isnan(best) or better else best
        out.append(best)
    return out


def tuning_blocks(ctx, meta: dict, fam: str, df: pd.DataFrame) -> list:
    """The tables of :func:`tuning_tables` and, for a study folder, one figure per training
    set (at most four): each method's best admissible value so far against the trial number,
    so that a method that needs many trials to get where another starts says so. ``ctx``:
    the family's report.section.SectionContext (the drawing kit)."""
    m = ctx.record.metric(ctx.record.primary) if ctx.record.primary else None
    caption = (m.caption or m.name) if m is not None else ""
    out = tuning_tables(meta, fam, df, caption)
    tu = meta.get("study")
    if not out or "tuning" in meta or not isinstance(tu, dict):
        return out
    direction = tu.get("direction", "higher")
    out.insert(
        0,
        ctx.para(
            f"**A tune's study folder.** Every row of this family's tables and every point of "
            f"its figures is a trial of an equal-budget tune ({tu.get('label', '')}): each "
            f"method, peers included, ran the same {tu.get('trials')} trials per study (its "
            "defaults first). So a method's best admissible row here — in the Algorithms "
            f"ranking, in the family's own best-run tables and on its quality–cost fronts — is "
            f"its best admissible point after {tu.get('trials')} trials, against the same for "
            "every other method; a method with no declared space has its one default row."
        ),
    )
    sets: dict[tuple, list[dict]] = {}
    for st in tu.get("studies", []):
        if st.get("trial_log"):
            sets.setdefault(tuple(st["instances"]), []).append(st)
    for train, studies in list(sets.items())[:4]:
        fig, (ax,) = ctx.subplots(1, ncols=1, w=7.0, h=3.8)
        for i, st in enumerate(studies[:8]):
            y = best_so_far(st["trial_log"], direction)
            ax.step(range(len(y)), y, where="post", label=st["method"], **ctx.style(i))
        ax.set_xlabel("trial (0 = the defaults)")
        ax.set_ylabel(f"best admissible {caption or tu.get('primary')}")
        where = train[0] if len(train) == 1 else f"{len(train)} training instances"
        ax.set_title(where, fontsize=10, loc="left")
        ax.grid(alpha=0.3)
        ctx.legend(ax)
        out.append(
            ctx.figure(
                fig,
                f"tuning_{where}",
                f"Tuning on {where}: each method's best admissible value so far "
                f"({tu.get('primary')}, the median over the training instances) against the "
                f"trial number, {tu.get('trials')} trials each; a line starts at the first "
                "admissible trial.",
                verdict="Verdict: `meets_task` on every training instance (admissible).",
            )
        )
    return out


# ---------------------------------------------------------------- default and tuned rows named


def _roles(tuning: dict, rows: pd.DataFrame) -> dict[tuple[str, str, str], dict]:
    """(instance, method label, backend) -> what that row is in a run of a tuned suite:
    ``role`` default / tuned / default = tuned, the budget, and the primary's difference
    tuned − default on that instance."""
    out: dict[tuple[str, str, str], dict] = {}
    for r in rows.itertuples():
        n = f"{r.trials} trials" + (f" on {r.trained_on} instances" if r.trained_on > 1 else "")
        diff = r.tuned_value - r.default_value
        same = r.tuned == r.default
        base = {"budget": n, "diff": diff, "default_value": r.default_value,
                "tuned_value": r.tuned_value, "won": r.won}  # fmt: skip
        if same:
            out[(r.instance, r.default, r.backend)] = base | {"role": "default = tuned"}
        else:
            out[(r.instance, r.default, r.backend)] = base | {"role": "default"}
            out[(r.instance, r.tuned, r.backend)] = base | {"role": "tuned"}
    return out


def _bare(cell: str) -> str:
    """A method cell without its markup (bold, the peer mark, notes in parentheses)."""
    s = cell.replace("**", "").replace(" *(peer)*", "")
    return s.split(" (", 1)[0].split(" — ", 1)[0].strip()


def _note(info: dict, fmt) -> str:
    if info["role"] == "tuned":
        return f"tuned ({info['budget']}; {fmt(info['diff'])} vs its default)"
    if info["role"] == "default":
        return f"default (its tuned row: {fmt(info['diff'])})"
    why = {"default": "the defaults stayed best", "none": "no admissible trial",
           "nothing to tune": "nothing to tune"}.get(info["won"], info["won"])  # fmt: skip
    return f"default = tuned ({why})"


def _signed(v: float) -> str:
    return "–" if not math.isfinite(v) else f"{v:+.3g}"


def annotate_algorithms(blocks: list, meta: dict, fam: str, df: pd.DataFrame) -> list:
    """In a run of a tuned suite, each row of the Algorithms table names what it is: the
    method's default row, its tuned row (the budget, the difference on that instance), or
    both at once. Other runs: ``blocks`` unchanged."""
    from .doc import Table

    tu = meta.get("tuning")
    if not isinstance(tu, dict) or tu.get("family") != fam:
        return blocks
    roles = _roles(tu, tuned_rows(tu, df))
    for b in blocks:
        back = [h for h in getattr(b, "headers", []) if "backend" in h]
        if not isinstance(b, Table) or not ({"instance", "method"} <= set(b.headers) and back):
            continue
        i, m, k = b.headers.index("instance"), b.headers.index("method"), b.headers.index(back[0])
        for row in b.rows:
            backend = row[k].split(" · ")[0].strip("`")
            info = roles.get((row[i].strip("`"), _bare(row[m]), backend))
            if info is not None:
                row[m] = f"{row[m]} — {_note(info, _signed)}"
        b.caption += (
            f" Tuned rows (a run of a tuned suite: {tu.get('label', '')}): each method's "
            "default row and its tuned row, named so, with the budget and the difference of "
            "the primary metric on the instance (tuned − default)."
        )
    return blocks


def annotate_picks(picks: list, meta: dict, fam: str, df: pd.DataFrame) -> list:
    """The overview's best algorithm per instance, in a run of a tuned suite: whether the
    best (and the runner-up) is a method's default or tuned row, and by how much the tuned
    row differs from the default there."""
    import dataclasses

    tu = meta.get("tuning")
    if not isinstance(tu, dict) or tu.get("family") != fam:
        return picks
    roles = _roles(tu, tuned_rows(tu, df))
    out = []
    for p in picks:
        changes = {}
        for field in ("best", "runner_up"):
            text = getattr(p, field, "")
            label, _, backend = str(text).partition(" · ")
            info = roles.get((p.what, _bare(label), backend.split(" ")[0]))
            if info is not None:
                changes[field] = f"{text} — {_note(info, _signed)}"
        out.append(dataclasses.replace(p, **changes) if changes else p)
    return out
