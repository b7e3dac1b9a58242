"""C from casadi, shared by every compiled path of the suite (``ik_targets``' ``casadi:codegen``
backend, the ``redundancy`` step kernel of ``qp_tube``): the C compiler probe, casadi's
generated source of a Function, and the compiled-library cache.

* The compiler is ``$CC`` (default gcc, then cc), flags :data:`CFLAGS` (``-O2``: the cache
  must stay portable between machines of the same architecture, so no ``-march=native``).
* A source is compiled once per machine into ``$XDG_CACHE_HOME/trajbench/codegen/<sha256 of
  source + compiler + its version + flags>.so`` (``TRAJBENCH_CODEGEN_DIR`` overrides the
  folder), written under a temporary name and renamed, so parallel workers never see a
  partial file; a later call with the same source finds it there.
* ``TRAJBENCH_NO_CODEGEN=1`` makes :func:`probe` report "unavailable" (for tests of the paths
  without a compiler).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

CFLAGS = ("-O2", "-shared", "-fPIC")

_PROBE: tuple[bool, str, str] | None = None


def compiler() -> str | None:
    """Path of the C compiler: ``$CC`` if set, else gcc, else cc (None when none is found)."""
    cands = [os.environ["CC"]] if os.environ.get("CC") else ["gcc", "cc"]
    for c in cands:
        p = shutil.which(c)
        if p:
            return p
    return None


def probe() -> tuple[bool, str, str]:
    """(available, version, reason): a C compiler that builds a shared library with libm
    (checked once per process)."""
    global _PROBE
    if _PROBE is not None:
        return _PROBE
    if os.environ.get("TRAJBENCH_NO_CODEGEN", "") not in ("", "0"):
        _PROBE = (False, "", "disabled by TRAJBENCH_NO_CODEGEN")
        return _PROBE
    cc = compiler()
    if cc is None:
        _PROBE = (False, "", "no C compiler found ($CC, gcc or cc on PATH)")
        return _PROBE
    try:
        import casadi as ca

        ver = (
            subprocess.run(
                [cc, "-dumpfullversion", "-dumpversion"],
                check=False,
                capture_output=True,
                text=True,
                timeout=20,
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
                check=False,
                capture_output=True,
                text=True,
                timeout=60,
            )
            if r.returncode != 0:
                _PROBE = (
                    False,
                    "",
                    f"C compiler {cc} cannot build a shared library: "
                    + (r.stderr.strip().splitlines() or ["?"])[-1],
                )
                return _PROBE
            ctypes.CDLL(str(Path(d, "t.so")))
        _PROBE = (
            True,
            f"casadi {ca.__version__}, {Path(cc).name} {ver[0] if ver else ''}".strip(),
            "",
        )
    except Exception as e:  # noqa: BLE001 — any failure makes the compiled paths unavailable
        _PROBE = (False, "", f"C compiler check failed ({type(e).__name__}: {e})")
    return _PROBE


def cache_dir() -> Path:
    """The folder of the compiled libraries (module doc)."""
    d = os.environ.get("TRAJBENCH_CODEGEN_DIR")
    if d:
        return Path(d)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "trajbench" / "codegen"


def casadi_source(function, name: str) -> str:
    """casadi's C code of ``function`` (doubles, 64-bit integers, no header, no main), to which
    a caller appends its own C around the generated entry ``function.name()``."""
    import casadi as ca

    cg = ca.CodeGenerator(
        name,
        {
            "with_header": False,
            "main": False,
            "mex": False,
            "casadi_real": "double",
            "casadi_int": "long long int",
        },
    )
    cg.add(function)
    return cg.dump()


def compile_library(src: str) -> Path:
    """Path of the compiled .so of this C source (compiled now unless already cached)."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found ($CC, gcc or cc)")
    ver = subprocess.run([cc, "--version"], check=False, capture_output=True, text=True).stdout
    h = hashlib.sha256("\0".join([src, cc, ver, *CFLAGS]).encode()).hexdigest()[:24]
    d = cache_dir()
    so = d / f"{h}.so"
    if so.exists():
        return so
    d.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=d, prefix=".build-") as tmp:
        c_file = Path(tmp, f"{h}.c")
        c_file.write_text(src)
        tmp_so = Path(tmp, f"{h}.so")
        r = subprocess.run(
            [cc, *CFLAGS, "-o", str(tmp_so), str(c_file), "-lm"],
            check=False,
            capture_output=True,
            text=True,
        )
        if r.returncode != 0:
            raise RuntimeError(f"C compile: {Path(cc).name} failed: {r.stderr[-2000:]}")
        os.replace(tmp_so, so)  # atomic: other workers see the whole file or none
    return so
