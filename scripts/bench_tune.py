"""The figures of issue 27 (equal-budget tuning), each from one command.

    .venv/bin/python scripts/bench_tune.py all --out /tmp/tune      # every target below
    .venv/bin/python scripts/bench_tune.py redundancy --quick       # a small version (dev)

Targets (bench/tune/, docs/architecture.md "Tuning"):

- ``redundancy``: ``trajbench generate`` a training set (seed 101) and a disjoint test set
  (seed 202) of redundancy instances over several robots, tune every method with the same
  ``--trials`` on the training set, evaluate on the test set; prints the default and tuned w
  gain per method on the test set, whether our best per-step method tuned is ≥ pink tuned on
  every test instance, and where tuning did not improve the test median.
- ``ik``: rtb, TRAC-IK and our LM (``ik_targets``) tuned with the same budget on training
  robots, evaluated on other robots: success and time before and after.
- ``timing``: 30 trials × the quick suite's 5 redundancy methods on one instance, 2 workers:
  the tune's wall time (target ≤ 2 min).
- ``dask``: the same study on a Dask cluster started here on loopback (``dask scheduler`` /
  ``dask worker``), its trials compared with the process executor's.
- ``reproduce``: ``trajbench run --suite tuned.toml`` of the redundancy tune again, its tuned
  rows against the evaluation's within the family's tolerance of the primary metric.

Seeds: the studies use ``--seed`` (0); the generated sets the seeds above. Develop with
``--quick``; the lead runs ``all`` on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from report.tuning import method_summary, tuned_rows  # noqa: E402

TB = [sys.executable, "-m", "bench"]
STAMP = time.strftime("%Y%m%d-%H%M%S")  # run ids of this invocation
TRAIN_SEED, TEST_SEED = 101, 202
RED_ROBOTS = "panda,iiwa14,ur5,xarm7,z1,kinova"  # ur5 (6 joints) runs position tasks
OUR_PER_STEP = ("gradient_projection", "qp", "qp_tube")
IK_TRAIN = ("panda", "ur5", "puma560")
IK_TEST = ("iiwa14", "stanford", "xarm7", "z1")


def sh(*args: str, out: Path | None = None) -> subprocess.CompletedProcess:
    """Run a trajbench command, fail loudly (stderr shown) when it fails."""
    t0 = time.perf_counter()
    p = subprocess.run([*TB, *args], cwd=ROOT, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"failed ({p.returncode}): trajbench {' '.join(args)}\n{p.stderr[-3000:]}")
    if out is not None:
        out.write_text(p.stdout)
    print(f"# {time.perf_counter() - t0:6.1f} s  trajbench {' '.join(args)}", file=sys.stderr)
    return p


def evaluation(run_dir: Path) -> tuple[dict, pd.DataFrame]:
    meta = json.loads((run_dir / "run.json").read_text())
    fam = meta["tuning"]["family"]
    return meta, pd.read_csv(run_dir / f"{fam}.csv", dtype={"meets_task": str})


def tune(out: Path, run_id: str, *args: str) -> tuple[Path, Path]:
    run_id = f"{run_id}-{STAMP}"
    sh("tune", *args, "--out", str(out), "--run-id", run_id, "--no-rerun")
    return out / run_id, out / f"{run_id}-eval"


def table(summary: pd.DataFrame, value: str) -> str:
    cols = ["method", "backend", "instances", "default_median", "tuned_median", "better",
            "worse", "default_meets_task", "tuned_meets_task", "default_time_s", "tuned_time_s",
            "trials", "tuning_wall_s", "won", "params"]  # fmt: skip
    s = summary[cols].rename(
        columns={"default_median": f"default {value}", "tuned_median": f"tuned {value}"}
    )
    return s.to_markdown(index=False, floatfmt=".4g")


# ---------------------------------------------------------------- targets


def redundancy(a) -> Path:
    n_train, n_test = (4, 6) if a.quick else (a.train, a.test)
    trials = 8 if a.quick else a.trials
    train, test = a.train_suite, a.test_suite
    if train is None or test is None:  # generated: counts per robot
        train, test = a.out / "red_train.toml", a.out / "red_test.toml"
        k = len(a.robots.split(","))
        for path, n, seed in ((train, n_train, TRAIN_SEED), (test, n_test, TEST_SEED)):
            sh("generate", "--family", "redundancy", "--robot", a.robots, "--count",
               str(-(-n // k)), "--seed", str(seed), out=path)  # fmt: skip
    study, ev = tune(a.out, "red", "--family", "redundancy", "--tune-on", str(train),
                     "--evaluate-on", str(test), "--method", a.methods, "--trials", str(trials),
                     "--seed", str(a.seed), "--workers", str(a.workers))  # fmt: skip
    meta, df = evaluation(ev)
    rows = tuned_rows(meta["tuning"], df)
    summ = method_summary(rows, meta["tuning"]["direction"])
    print(f"\n## Redundancy: {meta['tuning']['label']}, {trials} trials per method\n")
    print(table(summ, "w gain %"))
    ours = summ[summ["method"].isin(OUR_PER_STEP)]
    if not ours.empty and "pink" in set(summ["method"]):
        # our best per-step method: the highest tuned median among those meeting the task on
        # the most test instances
        best = ours.sort_values(["tuned_meets_task", "tuned_median"], ascending=False)
        best = best.iloc[0]["method"]
        a_ = rows[rows["method"] == best].set_index("instance")
        p_ = rows[rows["method"] == "pink"].set_index("instance")
        ok = a_["tuned_meets_task"] & p_["tuned_meets_task"]
        ge = int(((a_["tuned_value"] >= p_["tuned_value"]) & a_["tuned_meets_task"]).sum())
        diff = a_["tuned_value"] - p_["tuned_value"]
        print(f"\nour best per-step method tuned: {best}; ≥ pink tuned (and meeting the task) on "
              f"{ge}/{len(a_)} test instances; both meet it on {int(ok.sum())}; worst "
              f"difference {diff.min():+.3g} points, median {diff.median():+.3g}")  # fmt: skip
        both = pd.DataFrame({best: a_["tuned_value"], "pink": p_["tuned_value"],
                             "difference": diff, f"{best} meets task": a_["tuned_meets_task"],
                             "pink meets task": p_["tuned_meets_task"]})  # fmt: skip
        print("\n" + both.to_markdown(floatfmt=".4g"))
    worse = summ[~(summ["tuned_median"] > summ["default_median"])]
    for _, r in worse.iterrows():
        print(f"tuning did not raise the test median of {r['method']}: default "
              f"{r['default_median']:.4g}, tuned {r['tuned_median']:.4g} ({r['won']})")  # fmt: skip
    cost = json.loads((study / "run.json").read_text())["study"]["wall_time_s"]
    print(f"tuning wall time {cost:.0f} s on {a.workers} workers; study {study}")
    return study


def ik(a) -> Path:
    targets = 100 if a.quick else 1000
    trials = 6 if a.quick else a.trials
    files = {}
    for name, robots, seed in (("train", IK_TRAIN, TRAIN_SEED), ("test", IK_TEST, TEST_SEED)):
        lines = [f'name = "ik_{name}"']
        for r in robots:
            lines += ["", "[[instance]]", 'family = "ik_targets"', f'name = "{r}_{name}"',
                      f'robot = "{r}"', f"targets = {targets}", f"seed = {seed}"]  # fmt: skip
        names = ", ".join(f'"{r}_{name}"' for r in robots)
        lines += ["", "[[case]]", 'family = "ik_targets"', f"instances = [{names}]",
                  'methods = ["lm", "rtb_ik_lm", "tracik"]',
                  'backends = ["casadi:codegen", "rtb:ik_LM", "trac_ik:pytracik"]']  # fmt: skip
        files[name] = a.out / f"ik_{name}.toml"
        files[name].write_text("\n".join(lines) + "\n")
    study, ev = tune(a.out, "ik", "--family", "ik_targets", "--suite", str(files["train"]),
                     "--tune-on", str(files["train"]),
                     "--evaluate-on", str(files["test"]), "--trials", str(trials), "--seed",
                     str(a.seed), "--workers", str(a.workers))  # fmt: skip
    meta, df = evaluation(ev)
    rows = tuned_rows(meta["tuning"], df)
    print(f"\n## IK targets: {meta['tuning']['label']}, {trials} trials per method\n")
    print(table(method_summary(rows, "higher"), "success"))
    per = rows[["method", "instance", "default_value", "tuned_value", "default_time_s",
                "tuned_time_s"]]  # fmt: skip
    print("\n" + per.to_markdown(index=False, floatfmt=".4g"))
    return study


def timing(a) -> Path:
    study, _ = tune(a.out, "timing", "--family", "redundancy", "--suite", "quick", "--instance",
                    a.instance, "--method", a.methods, "--trials", "30", "--seed", str(a.seed), "--workers", "2",
                    "--no-evaluate")  # fmt: skip
    meta = json.loads((study / "run.json").read_text())
    st = meta["study"]
    n = sum(s["trials"] for s in st["studies"])
    print(f"\n## Timing: {len(st['studies'])} methods, {n} trials on {a.instance}, 2 workers: "
          f"{st['wall_time_s']:.1f} s (target ≤ 120 s)")  # fmt: skip
    return study


def dask(a) -> None:
    """A scheduler and two single-threaded workers on loopback, started and stopped here."""
    exe = Path(sys.executable).with_name("dask")
    env = {"DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    import os

    env = {**os.environ, **env}
    log = a.out / "dask-scheduler.log"
    procs = [subprocess.Popen([str(exe), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard"], stdout=log.open("w"),
                              stderr=subprocess.STDOUT, env=env)]  # fmt: skip
    try:
        addr = None
        for _ in range(150):
            m = re.search(r"tcp://127\.0\.0\.1:\d+", log.read_text())
            if m:
                addr = m.group(0)
                break
            time.sleep(0.2)
        if addr is None:
            sys.exit("the Dask scheduler did not start: " + log.read_text()[-500:])
        procs.append(subprocess.Popen([str(exe), "worker", addr, "--nthreads", "1",
                                       "--nworkers", "2", "--no-dashboard"],
                                      stdout=(a.out / "dask-worker.log").open("w"),
                                      stderr=subprocess.STDOUT, env=env))  # fmt: skip
        common = [
            "--family",
            "redundancy",
            "--suite",
            "quick",
            "--instance",
            a.instance,
            "--method",
            a.methods,
            "--trials",
            str(8 if a.quick else 30),
            "--seed",
            str(a.seed),
            "--no-evaluate",
        ]
        sh("tune", *common, "--workers", "2", "--out", str(a.out), "--run-id", f"dask-proc-{STAMP}")
        sh("tune", *common, "--executor", "dask", "--scheduler", addr, "--out", str(a.out),
           "--run-id", f"dask-remote-{STAMP}")  # fmt: skip
    finally:
        for p in procs[::-1]:
            p.terminate()
            p.wait(timeout=20)

    def trials(name):
        m = json.loads((a.out / name / "run.json").read_text())
        logs = {
            s["method"]: [
                (t["params"], t["value"], t["admissible"]) for t in s.get("trial_log", [])
            ]
            for s in m["study"]["studies"]
        }
        return m, logs  # fmt: skip

    mp, lp = trials(f"dask-proc-{STAMP}")
    md, ld = trials(f"dask-remote-{STAMP}")
    same = {k: lp[k] == ld[k] for k in lp}
    print(f"\n## Dask: {md['scheduler']} ({md['workers']} workers): "
          f"{md['study']['wall_time_s']:.1f} s against {mp['study']['wall_time_s']:.1f} s on "
          f"process; same trials per method: {same}")  # fmt: skip


def reproduce(a, study: Path) -> None:
    ev = study.parent / f"{study.name}-eval"
    suite = study / "tuned.toml"
    sh("run", "--suite", str(suite), "--workers", str(a.workers), "--out", str(a.out),
       "--run-id", f"{study.name}-again", "--no-rerun")  # fmt: skip
    meta, df1 = evaluation(ev)
    _, df2 = evaluation(a.out / f"{study.name}-again")
    tu = meta["tuning"]
    rec = meta["families"][tu["family"]]
    tol = next(m.get("tolerance") for m in rec["metrics"] if m["name"] == tu["primary"])
    r1, r2 = tuned_rows(tu, df1), tuned_rows(tu, df2)
    d = (r1["tuned_value"] - r2["tuned_value"]).abs()
    lim = tol[1] + tol[0] * r1["tuned_value"].abs()
    bad = r1[~(d <= lim) & ~(r1["tuned_value"].isna() & r2["tuned_value"].isna())]
    print(f"\n## Reproduction: run --suite {suite} again: {len(r1) - len(bad)}/{len(r1)} tuned "
          f"rows within the tolerance (rel {tol[0]:g}, abs {tol[1]:g}) of {tu['primary']}; "
          f"largest difference {d.max():.3g}")  # fmt: skip
    for _, r in bad.iterrows():
        print(f"  differs: {r['method']} on {r['instance']}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("target", choices=["all", "redundancy", "ik", "timing", "dask", "reproduce"])
    p.add_argument("--out", type=Path, default=Path("/tmp/trajbench-tune"))
    p.add_argument("--quick", action="store_true", help="small sets and budgets (development)")
    p.add_argument("--trials", type=int, default=30)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--train", type=int, default=12, help="redundancy training instances")
    p.add_argument("--test", type=int, default=36, help="redundancy test instances")
    p.add_argument("--robots", default=RED_ROBOTS)
    p.add_argument("--train-suite", type=Path, help="redundancy training suite (no generate)")
    p.add_argument("--test-suite", type=Path, help="redundancy test suite (no generate)")
    p.add_argument("--methods", default="pinv,gradient_projection,qp,qp_tube,pink")
    p.add_argument("--instance", default="panda_line_coarse", help="timing / dask instance")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    if a.target in ("all", "redundancy", "reproduce"):
        study = redundancy(a)
        if a.target != "redundancy":
            reproduce(a, study)
    if a.target in ("all", "ik"):
        ik(a)
    if a.target in ("all", "timing"):
        timing(a)
    if a.target in ("all", "dask"):
        dask(a)
    print(f"\n(output in {a.out})")


if __name__ == "__main__":
    main()
