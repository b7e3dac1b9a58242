"""The one module that touches the rerun API (rerun-sdk pinned to 0.41.0).

One recording per family per run, ``<family>.rrd``, built after the cases from the series each
case saved (so ``--resume`` still yields one complete recording). Entities live under
``/<instance>/<method>/<backend>/<settings>/…``; time series go in bulk with ``send_columns``.
Series key conventions are documented in bench/registry.py.

A recording a team can keep (docs/gate.md, "Run folders a team can keep"): a case whose series
equal, to :data:`SAME_RTOL`, those of a case already logged of the same instance, method and
settings (QP backends solving the same steps return the same trajectory) is logged as one
line naming that case, not again; a time series longer than :data:`MAX_SAMPLES` samples is
decimated to that many (evenly in time, the last sample kept), a path or curve to
:data:`MAX_POINTS` points, a distribution to as many of its quantiles, an animation to
:data:`MAX_FRAMES` frames. The series files under ``series/`` keep every sample (the report
reads them); what the recording cut is returned and recorded in run.json
(``recordings_cut``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .results import KEY_COLUMNS, load_series


def entity_root(key: dict) -> str:
    import rerun as rr

    return "/" + "/".join(rr.escape_entity_path_part(str(key[c])) for c in KEY_COLUMNS[1:])


MAX_SAMPLES = 1000  # samples of a time series in the recording (a plot needs no more)
MAX_POINTS = 2000  # points of a 3D path or a 2D curve
MAX_FRAMES = 100  # frames of an animated skeleton
SAME_RTOL = 1e-6  # series equal to this (and 1e-9 absolute) are the same trajectory


def _thin(n: int, m: int) -> np.ndarray:
    """Indices of ``m`` samples of ``n`` spread evenly, the first and the last kept."""
    if n <= m:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, m).round().astype(int))


def _same(a: dict, b: dict) -> bool:
    if set(a) != set(b):
        return False
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.shape != y.shape or x.dtype.kind not in "fiub" or y.dtype.kind not in "fiub":
            return False
        if not np.allclose(x, y, rtol=SAME_RTOL, atol=1e-9, equal_nan=True):
            return False
    return True


def write_family_recording(run_dir: Path, family: str, run_id: str) -> Path | None:
    """Write ``<family>.rrd`` from the saved series; returns its path (None when no series).
    What was left out or decimated is in :data:`LAST_CUT` (run.json ``recordings_cut``)."""
    import rerun as rr

    cases = load_series(run_dir, family)
    LAST_CUT.clear()
    if not cases:
        return None
    path = Path(run_dir) / f"{family}.rrd"
    rec = rr.RecordingStream("trajbench", recording_id=f"{run_id}-{family}")
    rec.save(str(path))
    logged: dict = {}  # (instance, method, settings) -> [(root, series)] already logged
    cut = {"cases": len(cases), "logged": 0, "same_as_another": 0, "decimated": {}}
    for key, series in cases:
        root = entity_root(key)
        peers = logged.setdefault((key["instance"], key["method"], key["settings"]), [])
        twin = next((r for r, s in peers if _same(series, s)), None)
        if twin is not None:
            rec.log(f"{root}/same_as", rr.TextDocument(f"same trajectory as {twin}"), static=True)
            cut["same_as_another"] += 1
            continue
        peers.append((root, series))
        _log_case(rec, root, series, cut["decimated"])
        cut["logged"] += 1
    rec.flush()
    rec.disconnect()
    LAST_CUT.update(cut)
    return path


#: what the last write_family_recording left out: cases, logged, same_as_another, and per
#: series key [samples before, samples kept] for the largest case decimated
LAST_CUT: dict = {}


def _note(cut: dict, name: str, before: int, after: int) -> None:
    if after < before and before > cut.get(name, (0, 0))[0]:
        cut[name] = (int(before), int(after))


def _log_case(rec, root: str, s: dict, cut: dict | None = None) -> None:
    import rerun as rr

    cut = {} if cut is None else cut
    t = s.get("t")
    keep = _thin(len(t), MAX_SAMPLES) if t is not None else None
    for k, v in s.items():
        v = np.asarray(v)
        name = k.split("/", 1)[1] if "/" in k else k
        if k.startswith("ts/") and t is not None and v.shape[0] == len(t):
            cols = v.reshape(len(t), -1)[keep]
            _note(cut, k, len(t), len(keep))
            for j in range(cols.shape[1]):
                ent = f"{root}/{name}" + (f"/{j}" if cols.shape[1] > 1 else "")
                rec.send_columns(
                    ent,
                    indexes=[rr.TimeColumn("t", duration=t[keep].astype(float))],
                    columns=rr.Scalars.columns(scalars=cols[:, j].astype(float)),
                )
        elif k.startswith("path3d/") and v.ndim == 2 and v.shape[1] == 3:
            idx = _thin(len(v), MAX_POINTS)
            _note(cut, k, len(v), len(idx))
            rec.log(f"{root}/scene/{name}", rr.LineStrips3D([v[idx]]), static=True)
        elif k.startswith("curve2d/") and v.ndim == 2 and v.shape[1] == 2:
            idx = _thin(len(v), MAX_POINTS)
            _note(cut, k, len(v), len(idx))
            rec.log(f"{root}/{name}", rr.LineStrips2D([v[idx]]), static=True)
        elif k == "skeleton3d" and v.ndim == 3:
            idx = _thin(v.shape[0], MAX_FRAMES)
            _note(cut, k, v.shape[0], len(idx))
            frames = np.linspace(0, len(t) - 1, v.shape[0]).astype(int) if t is not None else None
            for i in idx:
                if frames is not None:
                    rec.set_time("t", duration=float(t[frames[i]]))
                else:
                    rec.set_time("frame", sequence=int(i))
                rec.log(f"{root}/scene/arm", rr.LineStrips3D([v[i]]))
            rec.reset_time()
        elif k.startswith("dist/") and v.ndim == 1 and len(v):
            q = np.sort(v.astype(float))[_thin(len(v), MAX_POINTS)]  # its quantiles
            _note(cut, k, len(v), len(q))
            rec.send_columns(
                f"{root}/{name}",
                indexes=[rr.TimeColumn("sample", sequence=np.arange(len(q)))],
                columns=rr.Scalars.columns(scalars=q),
            )


def recording_entities(path: Path) -> set[str]:
    """Entity paths in an .rrd, read back with rerun's own reader (used by the tests)."""
    from rerun.chunk import RrdReader

    return {c.entity_path for c in RrdReader(path).stream().to_chunks()}
