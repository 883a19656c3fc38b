"""Imports sit at module level (issue 19): an AST scan of python/ and bench/ for imports inside functions.

A function-local import is allowed only for an optional dependency (`OPTIONAL`, by module name), where the
import itself is the check that the dependency is there, or where it would cost every command that never uses
it. Anything else local hides an import cycle or a missing dependency until the line runs: move it to the top
of the module (or break the cycle).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCANNED = ("python", "bench")

# module name (or a parent package) -> why it may be imported inside a function
OPTIONAL = {
    "pydrake": "the drake extra (--sim drake, bench_drake, bench_zmp's peer)",
    "locoqp.simulation.drake_plant": "imports pydrake at module level (the drake extra)",
    "ray": "the sweep extra",
    "pyarrow": "the sweep extra (Parquet output when present)",
    "numba": "the compiled contact read, with a NumPy fallback; about 1 s to import",
    "mujoco.viewer": "loads GLFW, which needs a display (--viewer only)",
    "imageio_ffmpeg": "--video only; one clear error without it",
    "locoqp._mujoco_loop": "an optional compiled module (built when the mujoco wheel's headers are found)",
    # the solver benchmarks' peers (the bench extra)
    "daqp": "bench peer", "quadprog": "bench peer", "proxsuite": "bench peer", "osqp": "bench peer",
    "piqp": "bench peer", "clarabel": "bench peer", "casadi": "bench peer", "highspy": "bench peer",
    "gurobipy": "bench peer",
}

def _package(path: Path) -> str:
    rel = path.relative_to(ROOT / "python").with_suffix("") if path.is_relative_to(ROOT / "python") else None
    return ".".join(rel.parts[:-1]) if rel else ""


def imported_modules(node: ast.AST, path: Path) -> list:
    """The absolute module names an Import / ImportFrom node loads (``from a import b``: a and a.b)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    base = node.module or ""
    if node.level:
        parts = _package(path).split(".")
        parent = ".".join(parts[: len(parts) - node.level + 1])
        base = f"{parent}.{base}" if base else parent
    return [base] + [f"{base}.{a.name}" for a in node.names]


def is_optional(module: str) -> bool:
    return any(module == name or module.startswith(name + ".") for name in OPTIONAL)


def local_imports(path: Path) -> list:
    """(line, module) of every import inside a function of ``path`` that loads no optional dependency."""
    found = set()
    for fn in ast.walk(ast.parse(path.read_text(), str(path))):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(fn):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                modules = imported_modules(node, path)
                if not any(is_optional(m) for m in modules):
                    found.add((node.lineno, modules[0]))
    return sorted(found)


def scan() -> list:
    """(file, line, module) of the local imports of python/ and bench/ that `OPTIONAL` does not allow."""
    out = []
    for top in SCANNED:
        for path in sorted((ROOT / top).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            out += [(rel, line, module) for line, module in local_imports(path)]
    return out


def test_no_function_local_import_except_of_optional_dependencies():
    found = scan()
    assert not found, "imports inside functions (move them to module level, or add an optional dependency to " \
                      "OPTIONAL):\n" + "\n".join(f"{f}:{line}: {m}" for f, line, m in found)


def test_the_scan_finds_a_local_import_and_allows_an_optional_one(tmp_path):
    """Negative control: a local import of a required module is found; one of pydrake is allowed."""
    pkg = ROOT / "python" / "locoqp" / "simulation"
    src = tmp_path / "m.py"
    src.write_text("import scipy\n\n\ndef f():\n    import numpy\n    from pydrake.math import RigidTransform\n")
    assert local_imports(src) == [(5, "numpy")]
    fake = pkg / "factory.py"  # a relative import resolves against the file's package
    node = ast.parse("from .drake_plant import DrakePlant").body[0]
    assert imported_modules(node, fake)[0] == "locoqp.simulation.drake_plant"
    assert is_optional("pydrake.math") and not is_optional("pydrakex")
