"""The ``trajbench`` command line: parses, then calls the harness (``run`` through
:mod:`bench.run`). Bad input: one line on stderr, exit code 2."""

from __future__ import annotations

import argparse
import json
import re
import sys

from .registry import InputError
from .run import RunOptions, start_run, summary_lines
from .suites import Filters


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump
        raise InputError(f"{self.prog}: {message}")


def _csv(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _add_filters(p: argparse.ArgumentParser) -> None:
    p.add_argument("--family", action="append", help="family name(s), comma-separated")
    p.add_argument("--instance", action="append", help="instance name(s)")
    p.add_argument("--method", action="append", help="method name(s) or spec(s) like dls(k=0.01)")
    p.add_argument("--backend", action="append", help="backend name(s), e.g. direct:daqp")
    p.add_argument("--settings", action="append", help="default, low_accuracy, high_accuracy")
    p.add_argument("--repeat", type=int, help="repeats per case (overrides the suite)")
    p.add_argument(
        "--timeout",
        type=float,
        help="seconds per case × repeat (default: the suite's, 600; nightly 60)",
    )


def _flat(v):
    if not v:
        return None
    out = []
    for s in v:
        out += _csv(s) if "(" not in s else [s]
    return out


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="trajbench",
        description="Benchmarks for robot kinematics, dynamics and "
        "trajectory-planning optimisation problems.",
    )
    sub = p.add_subparsers(dest="cmd", parser_class=_Parser)
    sub.required = True
    ls = sub.add_parser("list", help="list families, instances, methods, backends or suites")
    ls.add_argument(
        "what",
        nargs="?",
        default="families",
        choices=["families", "instances", "methods", "backends", "suites", "robots"],
    )
    ls.add_argument("--family", action="append")
    r = sub.add_parser("run", help="run a suite")
    r.add_argument("--suite", default="quick", help="quick, nightly or a path to a .toml file")
    _add_filters(r)
    r.add_argument("--executor", default="process", choices=["serial", "process", "dask"])
    r.add_argument("--workers", type=int, help="worker processes (default: the core count)")
    r.add_argument("--scheduler", help="Dask scheduler address tcp://HOST:PORT")
    r.add_argument("--out", default="results", help="parent folder of the run folder")
    r.add_argument("--run-id", help="run folder name (default: a timestamp)")
    r.add_argument("--resume", action="store_true", help="complete an interrupted run")
    r.add_argument("--no-rerun", action="store_true", help="do not write .rrd recordings")
    rp = sub.add_parser("report", help="build report/ from a run folder")
    rp.add_argument("run_dir")
    rp.add_argument("--baseline", help="a run folder to compare with (adds a changes section)")
    c = sub.add_parser("compare", help="compare two runs; exit 1 on a regression")
    c.add_argument("base_dir")
    c.add_argument("new_dir")
    c.add_argument("--json", action="store_true", help="print JSON instead of Markdown")
    n = sub.add_parser("nightly", help="run the nightly suite, compare with the last, report")
    n.add_argument("--out", default="results")
    n.add_argument("--baseline", help="run folder to compare with (default: latest nightly)")
    n.add_argument("--executor", default="process", choices=["serial", "process", "dask"])
    n.add_argument("--workers", type=int)
    n.add_argument("--scheduler")
    n.add_argument("--suite", default="nightly", help=argparse.SUPPRESS)
    n.add_argument("--run-id", help=argparse.SUPPRESS)
    n.add_argument("--resume", action="store_true", help="complete an interrupted nightly run")
    n.add_argument("--no-rerun", action="store_true")
    n.add_argument("--timeout", type=float)
    return p


# ---------------------------------------------------------------- list


def cmd_list(a) -> int:
    from . import backends as bk
    from .registry import families, get_family

    fams = [get_family(f) for f in (_flat(a.family) or [])] or list(families().values())
    if a.what == "families":
        for f in fams:
            doc = " ".join((f.doc or "").split())
            doc = re.sub(r"^Family ``\w+``:\s*", "", doc)
            print(
                f"{f.name:12s} {len(f.instances):3d} instances, {len(f.methods):2d} methods  "
                f"{doc[:110]}"
            )
    elif a.what == "instances":
        for f in fams:
            print(f"# {f.name}: parameters (type, default)")
            for prm in f.params:
                print(f"    {prm.name:22s} {prm.type:18s} {json.dumps(prm.default):24s} {prm.doc}")
            print("  built-in instances:")
            for name, over in f.instances.items():
                print(f"    {name:28s} {json.dumps(over)[:110]}")
                if f.describe is not None:
                    print(f"    {'':28s} {f.describe(f.resolve_params(over, name))}")
    elif a.what == "methods":
        for f in fams:
            print(f"# {f.name}")
            for m in f.methods.values():
                avail = bk.expand(m.backends) or [m.default_backend]
                tag = " [peer]" if m.peer else ""
                print(f"    {m.name:22s}{tag} backends: {', '.join(avail)}")
                for prm in m.params:
                    print(f"        {prm.name}: {prm.type} = {prm.default!r}  {prm.doc}")
    elif a.what == "backends":
        print(f"{'backend':28s} {'kind':8s} {'available':9s} {'version':18s} reason")
        for b in bk.backend_table():
            print(
                f"{b.name:28s} {b.kind:8s} {'yes' if b.available else 'no':9s} "
                f"{b.version[:18]:18s} {b.reason}"
            )
    elif a.what == "suites":
        from .suites import builtin_suite

        for name in ("quick", "nightly"):
            s = builtin_suite(name)
            print(
                f"{name}: {len(s.selections)} selections over "
                f"{len({x.family for x in s.selections})} families, repeat {s.repeat}"
            )
        print("or a TOML file: trajbench run --suite my-suite.toml (see README)")
    elif a.what == "robots":
        from problems.robots import list_robots, load_robot

        for name in list_robots():
            row = load_robot(name).catalog_row()
            print(
                f"{row['name']} (n = {row['n']}, joints {row['joints']}, reach "
                f"{row['reach_m']:.3g} m, dynamics {row['dynamics']})"
            )
            for k in ("q_limits", "qd_max", "tau_max", "source"):
                print(f"    {k:9s} {row[k]}")
    return 0


# ---------------------------------------------------------------- run


def cmd_run(a, argv: list[str]) -> int:
    filters = Filters(
        *(_flat(getattr(a, k)) for k in ("family", "instance", "method", "backend", "settings")),
        repeat=a.repeat,
        timeout=a.timeout,
    )
    run_dir = start_run(RunOptions.from_args(a, filters), argv)
    for line in summary_lines(run_dir):
        print(line, file=sys.stderr)
    return 0


# ---------------------------------------------------------------- entry


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        a = build_parser().parse_args(argv)
        if a.cmd == "list":
            return cmd_list(a)
        if a.cmd == "run":
            return cmd_run(a, argv)
        if a.cmd == "report":
            from report.build import cmd_report

            return cmd_report(a)
        if a.cmd == "compare":
            from .compare import cmd_compare

            return cmd_compare(a)
        if a.cmd == "nightly":
            from .nightly import cmd_nightly

            return cmd_nightly(a, argv)
    except InputError as e:
        print(f"trajbench: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("trajbench: interrupted; complete the run with --resume", file=sys.stderr)
        return 130
    except Exception as e:  # OutputError and friends: still one line
        from .results import OutputError

        if isinstance(e, OutputError):
            print(f"trajbench: error: {e}", file=sys.stderr)
            return 2
        raise
    finally:
        if "bench.runner" in sys.modules:
            sys.modules["bench.runner"].discard_prestarted()
    return 0


if __name__ == "__main__":
    sys.exit(main())
