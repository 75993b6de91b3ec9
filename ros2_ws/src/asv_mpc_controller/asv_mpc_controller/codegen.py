"""Optional C code generation of the MPC's NLP functions, compiled once and cached on disk.

The expanded SX NLP's oracle functions (objective, constraints, their derivatives, the Hessian
of the Lagrangian) are generated as C, compiled with the system C compiler and loaded by IPOPT
from the shared library. The cache key is the SHA-256 of the generated source plus the compiler
command, so any change of the formulation, the vessel, the scenario or CasADi compiles anew, and
a stale library is never used. Compiling takes ~40 s on 2 cores; later builds load it at once.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import casadi as ca

DEFAULT_CACHE = Path(__file__).resolve().parents[4] / ".cache" / "mpc_codegen"


class CodegenError(RuntimeError):
    """The NLP could not be generated or compiled; the message says why."""


def cache_dir() -> Path:
    return Path(os.environ.get("ASV_MPC_CODEGEN_CACHE", str(DEFAULT_CACHE)))


def compiled_nlp(problem: dict[str, Any], probe: dict[str, Any], flags: str) -> Path:
    """Path of the compiled NLP library for ``problem`` (built if not cached).

    The cache key hashes the serialized symbolic NLP (fast: ~0.04 s) with the compiler command
    and the CasADi version. ``probe`` are nlpsol arguments for one throw-away solve: it makes
    CasADi create every oracle function IPOPT will ask the library for.
    """
    compiler = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if compiler is None:
        raise CodegenError("no C compiler (gcc/cc) on PATH; set MpcConfig.solver.codegen false")
    command = [compiler, *flags.split(), "-fPIC", "-shared"]
    graph = ca.Function("nlp", [problem["x"], problem["p"]], [problem["f"], problem["g"]])
    key = hashlib.sha256(graph.serialize().encode())
    key.update(" ".join(command).encode() + ca.__version__.encode())
    target = cache_dir() / f"mpc_nlp_{key.hexdigest()[:20]}.so"
    if target.exists():
        return target
    probe_solver = ca.nlpsol(
        "mpc_nlp",
        "ipopt",
        problem,
        {
            "expand": True,
            "print_time": False,
            "ipopt": {"print_level": 0, "max_iter": 1, "sb": "yes"},
        },
    )
    probe_solver(**probe)
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        try:
            os.chdir(tmp)
            probe_solver.generate_dependencies("mpc_nlp.c")
        finally:
            os.chdir(cwd)
        out = Path(tmp, "mpc_nlp.so")
        result = subprocess.run(
            [*command, "mpc_nlp.c", "-o", str(out), "-lm"], cwd=tmp, capture_output=True, text=True
        )
        if result.returncode != 0:
            raise CodegenError(f"compiling the MPC NLP failed: {result.stderr[-2000:]}")
        partial = target.with_suffix(f".{os.getpid()}.tmp")
        shutil.copyfile(out, partial)
        os.replace(partial, target)  # atomic: concurrent builders never see a partial file
    return target
