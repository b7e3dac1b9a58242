"""Compiled C code of the suite's symbolic functions: the C compiler, its probe and the
per-machine cache of shared libraries — one helper for every family that compiles casadi's
generated code (the ``ik_targets`` LM step, problems/ik/codegen.py; the ``min_time``
collocation NLP, problems/min_time/collocation.py).

* The compiler is ``$CC`` if set, else gcc, else cc.
* A library is compiled once per machine into ``$XDG_CACHE_HOME/trajbench/codegen/`` (or
  ``$TRAJBENCH_CODEGEN_DIR``), named by the sha256 of source + compiler + its version + flags;
  written under a temporary name and renamed, so parallel workers never see a partial file.
* ``TRAJBENCH_NO_CODEGEN=1`` makes compiled paths unavailable (for tests of the fallbacks).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

#: default flags of a shared library (the IK step: -O2; a large NLP may ask for -O1)
CFLAGS = ("-O2", "-shared", "-fPIC")

_PROBES: dict[tuple, tuple[bool, str, str]] = {}


def compiler() -> str | None:
    """Path of the C compiler: ``$CC`` if set, else gcc, else cc (None when none is found)."""
    cands = [os.environ["CC"]] if os.environ.get("CC") else ["gcc", "cc"]
    for c in cands:
        p = shutil.which(c)
        if p:
            return p
    return None


def cache_dir() -> Path:
    """The folder of the compiled libraries (created on the first compilation)."""
    d = os.environ.get("TRAJBENCH_CODEGEN_DIR")
    if d:
        return Path(d)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "trajbench" / "codegen"


def probe() -> tuple[bool, str, str]:
    """(available, version, reason): a C compiler that builds and loads a shared library with
    libm, and casadi to generate the code. Cached per (TRAJBENCH_NO_CODEGEN, CC, PATH), so a
    changed environment is probed again."""
    key = tuple(os.environ.get(k, "") for k in ("TRAJBENCH_NO_CODEGEN", "CC", "PATH"))
    if key not in _PROBES:
        _PROBES[key] = _probe()
    return _PROBES[key]


def _probe() -> tuple[bool, str, str]:
    if os.environ.get("TRAJBENCH_NO_CODEGEN", "") not in ("", "0"):
        return False, "", "disabled by TRAJBENCH_NO_CODEGEN"
    cc = compiler()
    if cc is None:
        return False, "", "no C compiler found ($CC, gcc or cc on PATH)"
    try:
        import casadi as ca

        ver = (
            subprocess.run(
                [cc, "-dumpfullversion", "-dumpversion"],
                capture_output=True,
                text=True,
                timeout=20,
                check=False,
            )
            .stdout.strip()
            .splitlines()
        )
        with tempfile.TemporaryDirectory() as d:
            src = Path(d, "t.c")
            src.write_text(
                "#include <math.h>\ndouble tb_t(double x){return sqrt(x)+atan2(x,1.0);}\n"
            )
            r = subprocess.run(
                [cc, *CFLAGS, "-o", str(Path(d, "t.so")), str(src), "-lm"],
                capture_output=True,
                text=True,
                timeout=60,
                check=False,
            )
            if r.returncode != 0:
                return (
                    False,
                    "",
                    f"C compiler {cc} cannot build a shared library: "
                    + (r.stderr.strip().splitlines() or ["?"])[-1],
                )
            ctypes.CDLL(str(Path(d, "t.so")))
        return True, f"casadi {ca.__version__}, {Path(cc).name} {ver[0] if ver else ''}".strip(), ""
    except Exception as e:  # noqa: BLE001 — any failure makes the compiled path unavailable
        return False, "", f"C compiler check failed ({type(e).__name__}: {e})"


def compile_library(src: str, flags: tuple[str, ...] = CFLAGS, prefix: str = "") -> Path:
    """Path of the shared library of C source ``src`` compiled with ``flags`` (compiled now
    unless already in the cache; ``prefix`` starts the file name)."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("codegen: no C compiler found ($CC, gcc or cc)")
    ver = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False).stdout
    h = hashlib.sha256("\0".join([src, cc, ver, *flags]).encode()).hexdigest()[:24]
    d = cache_dir()
    so = d / f"{prefix}{h}.so"
    if so.exists():
        return so
    d.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=d, prefix=".build-") as tmp:
        c_file = Path(tmp, f"{h}.c")
        c_file.write_text(src)
        tmp_so = Path(tmp, f"{h}.so")
        r = subprocess.run(
            [cc, *flags, "-o", str(tmp_so), str(c_file), "-lm"],
            capture_output=True,
            text=True,
            check=False,
        )
        if r.returncode != 0:
            raise RuntimeError(f"codegen: {Path(cc).name} failed: {r.stderr[-2000:]}")
        os.replace(tmp_so, so)  # atomic: other workers see the whole file or none
    return so


#: flags of a compiled NLP library (-O1: a third of -O2's compile time on casadi's generated
#: straight-line arithmetic, which -O2 barely speeds up)
NLP_CFLAGS = ("-O1", "-shared", "-fPIC")


def compiled_nlp(nlp: dict, name: str, flags: tuple[str, ...] = NLP_CFLAGS) -> Path:
    """Path of a shared library of the NLP's functions (f, g, their derivatives, the exact
    Hessian of the Lagrangian): casadi's ``generate_dependencies`` of an Ipopt solver on
    ``nlp`` (dict x, f, g, p), compiled into the cache (:func:`compile_library`, keyed by the
    source): an NLP whose structure repeats (same sizes and expressions, other parameter
    values) compiles once per machine. ``nlpsol(..., "ipopt", path)`` loads it."""
    import casadi as ca

    with tempfile.TemporaryDirectory() as d:
        cwd = os.getcwd()
        try:
            os.chdir(d)
            opts = {"ipopt": {"print_level": 0}, "print_time": False}
            ca.nlpsol(name, "ipopt", nlp, opts).generate_dependencies(f"{name}.c")
            src = Path(d, f"{name}.c").read_text()
        finally:
            os.chdir(cwd)
    return compile_library(src, flags, prefix=f"{name}_")
