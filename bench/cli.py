"""The ``trajbench`` command line: parses, then calls the harness (``run`` through
:mod:`bench.run`). Bad input: one line on stderr, exit code 2; a listing piped into ``head``
ends quietly."""

from __future__ import annotations

import argparse
import json
import os
import re
import sys

from .names import did_you_mean
from .registry import InputError, TrajbenchError, split_specs
from .run import RunOptions, summary_lines
from .suites import Filters

RUN_HELP = """\
Without --suite, the filters select from every built-in instance, method and available
backend (the built-in suite 'all'; settings 'default' unless --settings says otherwise);
with no filter at all, run runs the quick suite. With --suite, the filters narrow that
suite, and an empty selection says where they would have matched."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump, no doubled "trajbench:" prefix
        m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if m:
            choices = re.findall(r"'([^']*)'", m.group(2)) or m.group(2).split(", ")
            hint = did_you_mean(m.group(1), choices)
            if hint != ";":
                message = message.replace(m.group(0), f"invalid choice: '{m.group(1)}'{hint}")
                message += f" (choose from {', '.join(choices)})"
        raise InputError(f"{message} (see {self.prog} --help)")


def _add_filters(p: argparse.ArgumentParser) -> None:
    p.add_argument("--family", action="append", help="family name(s), comma-separated")
    p.add_argument("--instance", action="append", help="instance name(s)")
    p.add_argument(
        "--method",
        action="append",
        help="method name(s) or spec(s) like 'dls(k=0.01)' (its family's parameters: "
        "trajbench list methods); a sweep: 'qp_tube(k_w=10|100|1000)'",
    )
    p.add_argument("--backend", action="append", help="backend name(s), e.g. direct:daqp")
    p.add_argument("--settings", action="append", help="default, low_accuracy, high_accuracy")
    p.add_argument("--repeat", type=int, help="repeats per case (overrides the suite)")
    p.add_argument(
        "--timeout",
        type=float,
        help="seconds per case × repeat (default: the suite's, 600; nightly 60)",
    )


def _flat(v):
    """A repeatable option's values, comma-separated values split (not inside parentheses:
    ``--method "qp_tube(k_w=10,tube=0.9),dls"`` is two specs)."""
    if not v:
        return None
    return [t for s in v for t in split_specs(s)] or None


LISTS = ["families", "instances", "methods", "backends", "suites", "robots", "plugins"]


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="trajbench",
        description="Benchmarks for robot kinematics, dynamics and "
        "trajectory-planning optimisation problems.",
    )
    sub = p.add_subparsers(dest="cmd", parser_class=_Parser)
    sub.required = True
    ls = sub.add_parser(
        "list", help="list families, instances, methods, backends, suites, robots, plugins"
    )
    ls.add_argument("what", nargs="?", default="families", choices=LISTS)
    ls.add_argument("--family", action="append", help="only these families")
    ls.add_argument("--all", action="store_true", help="backends: also the unavailable ones")
    ls.add_argument(
        "--available",
        action="store_true",
        help="robots: also every URDF example-robot-data ships, with its joint count",
    )
    r = sub.add_parser(
        "run",
        help="run a suite, or the cases the filters select",
        description=RUN_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument(
        "--suite",
        default=None,
        help="quick, nightly, all, generated or a path to a .toml file (default: all when a "
        "filter selects, else quick)",
    )
    _add_filters(r)
    r.add_argument("--executor", default="process", choices=["serial", "process", "dask"])
    r.add_argument("--workers", type=int, help="worker processes (default: the core count)")
    r.add_argument(
        "--scheduler",
        help="Dask scheduler address tcp://HOST:PORT, or tls://HOST:PORT with Dask's TLS "
        "configuration (README: Dask)",
    )
    r.add_argument("--out", default="results", help="parent folder of the run folder")
    r.add_argument("--run-id", help="run folder name (default: a timestamp)")
    r.add_argument("--resume", action="store_true", help="complete an interrupted run")
    r.add_argument("--no-rerun", action="store_true", help="do not write .rrd recordings")
    r.add_argument(
        "--report", action="store_true", help="build the report when the run ends (as report)"
    )
    r.add_argument(
        "--dry-run",
        action="store_true",
        help="print the cases, runs and estimated duration of the selection, run nothing",
    )
    _add_tune(sub)
    rp = sub.add_parser("report", help="build report/ from a run folder")
    rp.add_argument("run_dir")
    rp.add_argument("--baseline", help="a run folder to compare with (adds a changes section)")
    c = sub.add_parser("compare", help="compare two runs; exit 1 on a regression")
    c.add_argument("base_dir")
    c.add_argument("new_dir")
    c.add_argument("--json", action="store_true", help="print JSON instead of Markdown")
    c.add_argument("--history", help="--out of the nightlies: take each case's noise from them")
    _add_export(sub)
    _add_generate(sub)
    n = sub.add_parser(
        "nightly",
        help="run the nightly suite, compare with the last, report",
        description="Run the nightly suite, compare it with the latest earlier nightly of the "
        "same selection on this machine, re-run what looks slower to confirm it, append it to "
        "the history store and write the report. One summary line on stdout, the details on "
        "stderr; exit 0 no regression, 1 regression, 2 bad input. The selection filters "
        "(--family, --repeat, ...) make a smoke run: it is compared only with smoke runs of "
        "the same selection and is never the full suite's baseline. Its size before it "
        "starts: trajbench run --suite nightly --dry-run (cases, runs, estimated duration); "
        "the measured time and disk of a quick run, a smoke and a full nightly: README, "
        "'How long and how big'.",
    )
    from .gate.nightly import add_arguments as nightly_arguments  # the nightly's options live there

    nightly_arguments(n, _add_filters)
    h = sub.add_parser("history", help="print the nightly history of the cases selected")
    from .gate.history import add_arguments as history_arguments

    history_arguments(h, _add_filters)
    return p


TUNE_HELP = """\
Give every method of the family, peers included, the same budget of trials over its declared
search space (trajbench list methods shows them), then run the tuned parameters beside the
defaults. Without --tune-on each instance of the selection is tuned on itself (train = test,
labelled so); --tune-on A --evaluate-on B tunes on A and evaluates on B (each a suite:
quick, nightly, all, a .toml file such as trajbench generate writes, or instance names).
Objective: the family's primary metric, the median over the training instances; a trial
that misses its task on any of them never wins. Output: the study folder OUT/RUN_ID (run.json
with every trial, the trials' CSV, tuned.toml) and the evaluation run OUT/RUN_ID-eval."""


def _add_tune(sub) -> None:
    """``trajbench tune``: equal-budget tuning (bench/tune/)."""
    t = sub.add_parser(
        "tune",
        help="tune every method with the same budget, evaluate the tuned parameters",
        description=TUNE_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    t.add_argument("--family", required=True, help="the family to tune")
    t.add_argument(
        "--suite",
        help="the suite whose methods (and, without --tune-on, instances) are tuned "
        "(default: quick; all with --tune-on or a filter)",
    )
    t.add_argument("--instance", action="append", help="instance name(s) (without --tune-on)")
    t.add_argument("--method", action="append", help="method name(s)")
    t.add_argument("--backend", action="append", help="the backend to tune a method on")
    t.add_argument("--settings", action="append", help="default, low_accuracy, high_accuracy")
    t.add_argument("--trials", type=int, default=30, help="trials per study, every method (30)")
    t.add_argument("--seed", type=int, default=0, help="the studies' seed (0)")
    t.add_argument("--sampler", default="auto", choices=["auto", "tpe", "grid"],
                   help="auto: a grid for one or two parameters, else TPE")  # fmt: skip
    t.add_argument("--tune-on", help="training instances: a suite or instance names")
    t.add_argument("--evaluate-on", help="test instances: a suite or instance names")
    t.add_argument("--timeout", type=float, help="seconds per case (default 600)")
    t.add_argument("--repeat", type=int, default=1, help="repeats of every evaluation case")
    t.add_argument("--no-evaluate", action="store_true", help="write tuned.toml, run nothing")
    t.add_argument("--executor", default="process", choices=["serial", "process", "dask"])
    t.add_argument("--workers", type=int, help="worker processes (default: the core count)")
    t.add_argument("--scheduler", help="Dask scheduler address tcp://HOST:PORT")
    t.add_argument("--out", default="results", help="parent folder of the study folder")
    t.add_argument("--run-id", help="study folder name (default: a timestamp + '-tune')")
    t.add_argument("--no-rerun", action="store_true", help="evaluation: no .rrd recordings")


def cmd_tune(a, argv: list[str]) -> int:
    """``tune``: :func:`bench.api.tune` with the parsed arguments."""
    from . import api

    res = api.tune(
        a.family,
        suite=a.suite,
        instance=_flat(a.instance),
        method=_flat(a.method),
        backend=_flat(a.backend),
        settings=_flat(a.settings),
        trials=a.trials,
        seed=a.seed,
        sampler=a.sampler,
        tune_on=a.tune_on,
        evaluate_on=a.evaluate_on,
        timeout=a.timeout,
        repeat=a.repeat,
        evaluate=not a.no_evaluate,
        executor=a.executor,
        workers=a.workers,
        scheduler=a.scheduler,
        out=a.out,
        run_id=a.run_id,
        rerun=not a.no_rerun,
        argv=argv,
    )
    if res.evaluation is not None:
        for line in summary_lines(res.evaluation.path):
            print(line, file=sys.stderr)
    print(res.study.path)
    return 0


def _add_export(sub) -> None:
    """``trajbench export qp-testset``: the QPs of the per-step families for qpbenchmark."""
    e = sub.add_parser("export", help="export problems for other tools (qp-testset: qpbenchmark)")
    e.add_argument("what", choices=["qp-testset"])
    e.add_argument("--family", action="append", help="redundancy, ik_tracking, ik_targets")
    e.add_argument("--instance", action="append", help="instances (default: the quick suite's)")
    e.add_argument("--out", required=True, help="folder of the test set")
    e.add_argument("--every", type=int, default=10, help="keep QP calls 0, N, 2N, ... (10)")
    e.add_argument("--backend", default="direct:daqp", help="backend driving the trajectory")
    e.add_argument("--settings", default="default", help="its accuracy preset")
    e.add_argument(
        "--runtime-limit", type=float, default=1.0, help="qpbenchmark's time limit per QP, s"
    )


def _add_generate(sub) -> None:
    """``trajbench generate``: a TOML suite of generated held-out instances on stdout."""
    g = sub.add_parser(
        "generate",
        help="write a TOML suite of seeded generated instances to stdout",
        description="Draw COUNT instances per family and robot from each family's seeded "
        "generator, each checked by the family's own validation, and write them as a TOML "
        "suite of fully resolved instances (every parameter written out; trajbench run "
        "--suite FILE runs it without the generator). Instance names are "
        "family-robot-sSEED-INDEX; the same seed gives the same file. A robot a family "
        "cannot run is skipped with one line on stderr.",
    )
    g.add_argument(
        "--family", action="append", help="families (default: every one with a generator)"
    )
    g.add_argument(
        "--robot",
        action="append",
        help="robot names, comma-separated (default: the roster, problems/robots/roster.py)",
    )
    g.add_argument("--count", type=int, default=1, help="instances per family and robot (1)")
    g.add_argument("--seed", type=int, default=0, help="the set's seed (0)")
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a parameter value for every instance of the families that have it "
        "(TOML syntax: targets=1000)",
    )
    g.add_argument("--name", default="generated", help="the suite's name (generated)")


def cmd_generate(a, argv: list[str]) -> int:
    """``generate``: :func:`bench.api.generate`; the TOML on stdout, skips on stderr."""
    from .generate import generate_set, parse_setting

    settings = dict(parse_setting(s) for s in a.set)
    gs = generate_set(
        _flat(a.family),
        _flat(a.robot),
        count=a.count,
        seed=a.seed,
        settings=settings,
        command="trajbench " + " ".join(argv),
    )
    for s in gs.skipped:
        print(f"trajbench: {s.line()}", file=sys.stderr)
    sys.stdout.write(gs.toml(a.name))
    return 0


def cmd_export(a, argv: list[str]) -> int:
    from .api import export_qp_testset
    from .export import QP_FAMILIES

    res = export_qp_testset(
        _flat(a.family) or list(QP_FAMILIES),
        a.out,
        every=a.every,
        instances=_flat(a.instance),
        backend=a.backend,
        settings=a.settings,
        runtime_limit=a.runtime_limit,
        argv=argv,
    )
    print(
        f"{res.problems} QPs ("
        + ", ".join(f"{f} {n}" for f, n in res.per_family.items())
        + f") in {res.path}; run: cd {res.path} && qpbenchmark {res.test_set.name} "
        f"--results-path results/{res.test_set.stem}.csv run --solver daqp --author NAME"
    )
    return 0


def _subparser(parser: argparse.ArgumentParser, cmd: str | None) -> argparse.ArgumentParser:
    for act in parser._actions:
        if isinstance(act, argparse._SubParsersAction) and cmd in act.choices:
            return act.choices[cmd]
    return parser


def _unrecognized(parser: argparse.ArgumentParser, cmd: str | None, extra: list[str]) -> str:
    """One line for arguments no option takes, with the closest option of that command."""
    sp = _subparser(parser, cmd)
    options = [o for a in sp._actions for o in a.option_strings if o.startswith("--")]
    first = extra[0].split("=")[0]
    hint = ";"
    if first.startswith("-"):  # compared without the dashes, so '--bogus' is not '--out'
        bare = {o.lstrip("-"): o for o in options}
        near = did_you_mean(first.lstrip("-"), bare)
        if near != ";":
            hint = f"; did you mean '{bare[near.split(chr(39))[1]]}'?"
    word = "argument" if len(extra) == 1 else "arguments"
    return (
        f"unrecognized {word}: {' '.join(extra)}"
        + (hint if hint != ";" else "")
        + f" (see {sp.prog} --help)"
    )


# ---------------------------------------------------------------- list


def _toml(v) -> str:
    """A parameter value as TOML (what a suite file would say)."""
    from .generate import toml_value

    return toml_value(v)


def _list_instances(fams) -> None:
    """Each family's parameters as TOML comments, then every built-in instance as the
    ``[[instance]]`` table a suite file would hold (complete: copy it, change it)."""
    print("# trajbench list instances: valid TOML; copy an [[instance]] into a suite file")
    for f in fams:
        print(f"\n# ---- {f.name}: parameters (type, default)")
        for prm in f.params:
            print(f"#   {prm.name:22s} {prm.type:18s} {json.dumps(prm.default):24s} {prm.doc}")
        for name, over in f.instances.items():
            print(f'\n[[instance]]\nfamily = "{f.name}"\nname = {_toml(name)}')
            for k, v in over.items():
                if v is not None:
                    print(f"{k} = {_toml(v)}")
            if f.describe is not None:
                print(f"# {f.describe(f.resolve_params(over, name))}")


def _list_backends(show_all: bool) -> None:
    """One row per backend name (a name of two kinds, casadi:fatrop, is one row); without
    ``--all`` only the available ones."""
    from . import backends as bk

    rows: dict[str, list] = {}
    for b in bk.backend_table():
        rows.setdefault(b.name, []).append(b)
    if show_all:
        print(f"{'backend':28s} {'kind':9s} {'available':9s} {'version':22s} reason")
    else:
        print(f"{'backend':28s} {'kind':9s} version")
    hidden = 0
    for name, infos in rows.items():
        ok = [b for b in infos if b.available]
        if not show_all:
            if not ok:
                hidden += 1
                continue
            kinds = ", ".join(b.kind for b in ok)
            print(f"{name:28s} {kinds:9s} {ok[0].version}{_from(ok[0].package)}")
            continue
        kinds = ", ".join(b.kind for b in infos)
        avail = "yes" if len(ok) == len(infos) else "no" if not ok else "as " + ok[0].kind
        reasons = "; ".join(
            (f"as {b.kind}: " if len(infos) > 1 else "") + b.reason for b in infos if b.reason
        )
        print(
            f"{name:28s} {kinds:9s} {avail:9s} {infos[0].version[:22]:22s} {reasons}"
            f"{_from(infos[0].package)}"
        )
    if hidden:
        print(f"({hidden} unavailable backends not shown: trajbench list backends --all)")


def _from(package: str) -> str:
    """Where a plugin's entry comes from, for listings ("" for this repository's own)."""
    return f"  [plugin: {package}]" if package else ""


def _list_plugins() -> None:
    """Every entry point of the three plugin groups, with its package, and whether it loaded."""
    from .plugins import GROUPS, plugins
    from .registry import plugin_families

    fams = {p.name: p for p in plugin_families()}
    print(f"{'group':20s} {'name':16s} {'package':30s} {'status':12s} entry point / reason")
    n = 0
    for g in GROUPS:
        for p in plugins(g):
            p = fams.get(p.name, p) if g == "trajbench.families" else p
            n += 1
            status = "ok" if p.available else "unavailable"
            print(f"{g:20s} {p.name:16s} {p.source:30s} {status:12s} {p.reason or p.value}")
    if not n:
        print("(no plugin installed: a package declares entry points in these groups; README, "
              "'Benchmark your own solver')")  # fmt: skip


def _list_robots(available: bool) -> None:
    from problems.robots import erd_robots_dir, list_robots, load_robot
    from problems.robots.plugins import robot_builders

    plugged = robot_builders()
    for name in list_robots():
        row = load_robot(name).catalog_row()
        print(
            f"{name} (n = {row['n']}, joints {row['joints']}, reach "
            f"{row['reach_m']:.3g} m, dynamics {row['dynamics']})"
            + (_from(plugged[name].source) if name in plugged else "")
        )
        for k in ("q_limits", "qd_max", "qdd_max", "tau_max", "source"):
            print(f"    {k:9s} {row[k]}")
    if not available:
        print(
            "(and every URDF example-robot-data ships, by name: trajbench list robots "
            "--available; your own: a [[robot]] table, README)"
        )
        return
    from problems.robots.definitions import erd_robot, erd_version
    from problems.robots.erd import erd_urdfs

    from .backends.base import quiet_output

    entries = {e.name: e for e in erd_urdfs().values()}
    builtin = set(list_robots())
    root = erd_robots_dir()
    print(
        f"\n# example-robot-data {erd_version()}: {len(entries)} URDFs under {root}{os.sep}\n"
        '# robot = "NAME" runs the chain below (base → tool: the arm up to its flange or tool '
        "link, a gripper's joints held still; limits from the URDF), or a [[robot]] table with "
        'example_robot_data = "NAME" and your own base/tool links; * = a built-in robot has '
        "this name (robot = NAME is the built-in one)"
    )
    print(f"{'name':28s} {'joints':>6s}  {'chain (base → tool)':46s} dyn  file")
    for e in entries.values():
        star = "*" if builtin & {e.name, *e.aliases} else ""
        also = f" (also: {', '.join(e.aliases)})" if e.aliases else ""
        try:
            with quiet_output():
                r = erd_robot(e.name)
        except ValueError as ex:
            why = " ".join(str(ex).split()).removeprefix(f"robot '{e.name}': ")
            print(f"{e.name + star:28s} {'-':>6s}  cannot load: {why}")
            continue
        chain = f"{r.urdf.base} → {r.urdf.tool}"
        print(
            f"{e.name + star:28s} {r.n:6d}  {chain:46s} {'yes' if r.has_dynamics else 'no ':3s}  "
            f"{e.path}{also}"
        )


def cmd_list(a) -> int:
    from . import backends as bk
    from .registry import families, get_family

    fams = [get_family(f) for f in (_flat(a.family) or [])] or list(families().values())
    if a.what == "families":
        from .registry import plugin_families

        plugged = {p.obj.name: p for p in plugin_families() if p.available}
        for f in fams:
            doc = " ".join((f.doc or "").split())
            doc = re.sub(r"^Family ``\w+``:\s*", "", doc)
            p = plugged.get(f.name)
            src = _from(p.source) if p is not None and p.obj is f else ""
            print(
                f"{f.name:12s} {len(f.instances):3d} instances, {len(f.methods):2d} methods  "
                f"{doc[:110]}{src}"
            )
        for p in plugin_families():
            if not p.available:
                print(f"{p.name:12s} unavailable plugin family ({p.source}): {p.reason}")
    elif a.what == "instances":
        _list_instances(fams)
    elif a.what == "methods":
        for f in fams:
            print(f"# {f.name}")
            for m in f.methods.values():
                avail = bk.expand(m.backends) or [m.default_backend]
                tag = " [peer]" if m.peer else ""
                print(f"    {m.name:22s}{tag} backends: {', '.join(avail)}")
                for prm in m.params:
                    tune = f"  [tune: {prm.space.describe()}]" if prm.space else ""
                    print(f"        {prm.name}: {prm.type} = {prm.default!r}{tune}  {prm.doc}")
    elif a.what == "backends":
        _list_backends(a.all)
    elif a.what == "suites":
        from .suites import NIGHTLY_GENERATED_REPEAT, builtin_suite

        for name in ("quick", "nightly"):
            s = builtin_suite(name, generated=False)
            print(
                f"{name}: {len(s.selections)} selections over "
                f"{len({x.family for x in s.selections})} families, repeat {s.repeat}"
                + (
                    f" (and the generated suite's cases, repeat {NIGHTLY_GENERATED_REPEAT})"
                    if name == "nightly"
                    else ""
                )
            )
        print(
            "all: every built-in instance × method × available backend (what the filters of "
            "run select from when --suite is not given)"
        )
        from problems.robots.roster import roster_names

        from .generate import GENERATED_SEED, GENERATED_TIME

        print(
            f"generated: one generated instance (seed {GENERATED_SEED}) of every family with a "
            f"generator on every roster robot that can run it ({len(roster_names())} robots), "
            f"every method at its defaults on its default backend ({GENERATED_TIME}); the "
            "nightly runs it too"
        )
        print("or a TOML file: trajbench run --suite my-suite.toml (see README)")
    elif a.what == "robots":
        _list_robots(a.available)
    elif a.what == "plugins":
        _list_plugins()
    return 0


# ---------------------------------------------------------------- run


def cmd_run(a, argv: list[str]) -> int:
    """``run``: :func:`bench.api.start` (what :func:`bench.api.run` calls) with the parsed
    arguments, then its summary lines."""
    from . import api

    filters = Filters.from_args(a)
    if a.dry_run:
        from .run import plan

        print(plan(RunOptions.from_args(a, filters)))
        return 0
    run = api.start(RunOptions.from_args(a, filters), argv)
    try:
        for line in summary_lines(run.path):
            print(line, file=sys.stderr)
    except (BrokenPipeError, OSError):  # the reader has gone; the run is complete
        pass
    return cmd_report(run.path, None) if a.report else 0


def cmd_report(run_dir, baseline) -> int:
    """``report`` (and ``run --report``): :meth:`bench.api.Run.report`, then one line."""
    import time
    from pathlib import Path

    from . import api

    t0 = time.perf_counter()
    md = api.Run(Path(run_dir)).report(baseline)
    print(
        f"report: {md} and {md.with_suffix('.html')} "
        f"({len(list(md.parent.glob('*.png')))} figures, {time.perf_counter() - t0:.1f} s)"
    )
    return 0


def cmd_compare(a) -> int:
    """``compare``: :func:`bench.api.compare`; Markdown or JSON on stdout, exit 1 on a
    regression."""
    from . import api

    cmp = api.compare(a.base_dir, a.new_dir, history=getattr(a, "history", None))
    if a.json:
        print(json.dumps(cmp.to_dict(), indent=2, default=str))
    else:
        print(cmp.markdown())
    sys.stdout.flush()
    return 1 if cmp.regression else 0


# ---------------------------------------------------------------- entry


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser()
        a, extra = parser.parse_known_args(argv)
        if extra:
            raise InputError(_unrecognized(parser, getattr(a, "cmd", None), extra))
        if a.cmd == "list":
            return cmd_list(a)
        if a.cmd == "run":
            return cmd_run(a, argv)
        if a.cmd == "tune":
            return cmd_tune(a, argv)
        if a.cmd == "report":
            return cmd_report(a.run_dir, a.baseline)
        if a.cmd == "compare":
            return cmd_compare(a)
        if a.cmd == "export":
            return cmd_export(a, argv)
        if a.cmd == "generate":
            return cmd_generate(a, argv)
        if a.cmd == "nightly":
            from .gate.nightly import cmd_nightly

            return cmd_nightly(a, argv)
        if a.cmd == "history":
            from .gate.history import cmd_history

            return cmd_history(a)
    except TrajbenchError as e:  # bad input, an unwritable folder: one line, exit 2
        print(f"trajbench: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # `trajbench list ... | head`: the reader has gone, so stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("trajbench: interrupted; complete the run with --resume", file=sys.stderr)
        return 130
    finally:
        if "bench.runner" in sys.modules:
            sys.modules["bench.runner"].discard_prestarted()
    return 0


if __name__ == "__main__":
    sys.exit(main())
