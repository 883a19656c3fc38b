#!/usr/bin/env python3
"""Mutation check: does each kind of check in the test suite fail when the code it guards is broken?

    python tests/mutations/check.py [--only ID ...] [--list] [--work DIR] [--out FILE.md]

For each mutation of ``catalog.MUTATIONS`` (replacements in source files, and the tests that must catch
them), in a copy of the tracked tree (plus the compiled modules of ``python/locoqp``):

1. the named tests run once on the unmutated copy and must pass (else the mutation's row says BASELINE FAILS);
2. each replacement's text must occur exactly once in its file (else STALE: the code moved on);
3. the replacements are applied, the named tests run (``pytest -x``), and the files are restored:
   KILLED when a test failed (pytest's exit code 1), SURVIVED when all passed (a weak test: strengthen it),
   ERROR for anything else (collection error, no test collected).

A mutation of C++ sources (``cpp/...``) rebuilds the compiled modules into the copy with CMake (a build
folder under --work, reused between runs: the first build takes minutes, later ones one translation unit),
and rebuilds again after restoring the file. The copy is refreshed from the working tree at each start
(only files whose content differs are rewritten, so the build stays incremental).

Prints a Markdown table (and writes it to --out): id, kind of check, what the mutation does, verdict, the
first failing test.
"""

from __future__ import annotations

import argparse
import filecmp
import hashlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from catalog import MUTATIONS  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
# one copy per checkout (two checkouts sharing a copy would run each other's sources and modules)
DEFAULT_WORK = Path(os.environ.get("TMPDIR", "/tmp")) / f"locoqp-mutations-{hashlib.sha1(str(ROOT).encode()).hexdigest()[:8]}"


def tracked_files(root: Path) -> list:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=root, capture_output=True, check=True).stdout
    return [p for p in out.decode().split("\0") if p]


def sync_tree(src: Path, dst: Path, modules: bool = True) -> None:
    """Copy the tracked files and (``modules``) the compiled modules of ``src`` into ``dst`` (rewriting only what
    differs)."""
    files = tracked_files(src)
    if modules:
        files += [str(p.relative_to(src)) for p in (src / "python" / "locoqp").glob("*.so")]
    for rel in files:
        a, b = src / rel, dst / rel
        if not a.is_file():
            continue  # deleted in the working tree
        if b.is_file() and filecmp.cmp(a, b, shallow=False):
            continue
        b.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(a, b)
    prefix = dst / "python" / "cmeel.prefix"  # the compiled modules' RPATH (a symlink to the venv's prefix)
    if (src / "python" / "cmeel.prefix").exists() and not prefix.exists():
        prefix.symlink_to((src / "python" / "cmeel.prefix").resolve())


def run_tests(tree: Path, tests: list) -> tuple:
    """(pytest exit code, first failing test or the last line of the output)."""
    env = {**os.environ, "PYTHONPATH": str(tree / "python")}
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests]
    proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
    lines = proc.stdout.splitlines()
    failed = [ln.split(" - ")[0].removeprefix("FAILED ").removeprefix("ERROR ") for ln in lines
              if ln.startswith(("FAILED ", "ERROR "))]
    detail = failed[0] if failed else (lines[-1] if lines else proc.stderr.strip().splitlines()[-1:])
    return proc.returncode, detail


class Builder:
    """CMake build of the compiled modules into the copy's python/locoqp (the development-build options)."""

    def __init__(self, tree: Path, build_dir: Path):
        self.tree, self.build_dir = tree, build_dir
        self.configured = (build_dir / "CMakeCache.txt").is_file()

    def build(self) -> None:
        if not self.configured:
            subprocess.run(["cmake", "-S", str(self.tree), "-B", str(self.build_dir), "-DCMAKE_BUILD_TYPE=Release",
                            f"-DPython_EXECUTABLE={sys.executable}",
                            f"-DLOCOQP_DEV_OUTPUT_DIR={self.tree / 'python' / 'locoqp'}"],
                           check=True, capture_output=True)
            self.configured = True
        proc = subprocess.run(["cmake", "--build", str(self.build_dir), "-j2"], capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError("the build failed:\n" + proc.stdout[-3000:] + proc.stderr[-3000:])


def apply(tree: Path, mutation) -> dict | str:
    """Apply the mutation's replacements; returns {path: original text}, or the reason it is stale."""
    originals = {}
    for rel, old, new in mutation.edits:
        path = tree / rel
        current = path.read_text()
        if current.count(old) != 1:
            restore(originals)
            return f"{rel}: the text occurs {current.count(old)} times, expected once"
        originals.setdefault(path, current)  # the first edit of a file keeps its original text
        path.write_text(current.replace(old, new))
    return originals


def restore(originals: dict) -> None:
    for path, text in originals.items():
        path.write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="+", metavar="ID", help="run these mutations only")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--work", type=Path, default=DEFAULT_WORK, help=f"the copy and its build (default {DEFAULT_WORK})")
    ap.add_argument("--out", type=Path, help="also write the table to this Markdown file")
    args = ap.parse_args(argv)
    chosen = [m for m in MUTATIONS if not args.only or m.id in args.only]
    unknown = set(args.only or ()) - {m.id for m in MUTATIONS}
    if unknown:
        ap.error(f"--only: unknown mutation(s) {', '.join(sorted(unknown))}; see --list")
    if args.list:
        for m in MUTATIONS:
            print(f"{m.id:24s} {m.kind:18s} {m.what}")
        return 0
    tree = args.work / "tree"
    builder = Builder(tree, args.work / "build")
    sync_tree(ROOT, tree, modules=not builder.configured)  # a copy with its own build keeps its modules
    if builder.configured or any(m.needs_build for m in chosen):
        # the unmutated modules of this tree (a no-op when up to date): a copy with its own build keeps its
        # modules, which must follow the C++ sources just synced even when no C++ mutation is chosen
        builder.build()
    rows, baseline = [], {}
    for m in chosen:
        t0 = time.perf_counter()
        key = tuple(m.tests)
        if key not in baseline:
            baseline[key] = run_tests(tree, m.tests)
        if baseline[key][0] != 0:
            rows.append((m, "BASELINE FAILS", str(baseline[key][1]), 0.0))
            continue
        originals = apply(tree, m)
        if isinstance(originals, str):
            rows.append((m, "STALE", originals, 0.0))
            continue
        try:
            if m.needs_build:
                builder.build()
            code, detail = run_tests(tree, m.tests)
        finally:
            restore(originals)
            if m.needs_build:
                builder.build()
        verdict = {0: "SURVIVED", 1: "KILLED"}.get(code, f"ERROR (pytest exit {code})")
        rows.append((m, verdict, str(detail) if code else "", time.perf_counter() - t0))
        print(f"{m.id}: {verdict} {detail if code else ''}", file=sys.stderr, flush=True)
    table = ["| mutation | kind of check | what it breaks | verdict | caught by |", "|---|---|---|---|---|"]
    for m, verdict, detail, _ in rows:
        table.append(f"| `{m.id}` | {m.kind} | {m.what} | {verdict} | {detail.replace('|', '/')} |")
    counts = {v: sum(1 for r in rows if r[1] == v) for v in ("KILLED", "SURVIVED")}
    table += ["", f"{counts['KILLED']} killed, {counts['SURVIVED']} survived, "
                  f"{len(rows) - counts['KILLED'] - counts['SURVIVED']} other, of {len(rows)} mutations."]
    text = "\n".join(table)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text + "\n")
    return 0 if counts["SURVIVED"] == 0 and counts["KILLED"] == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
