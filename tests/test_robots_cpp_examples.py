"""The C++ examples (cpp/examples: walk_replay, walk_mujoco) still compile against the C++ API's headers.

They are built only with -DLOCOQP_BUILD_EXAMPLES=ON, so an API change (e.g. of the walk bundle's controller set-up)
could break them unseen. Here each one is compiled with -fsyntax-only (no code generation: the cheapest check
that every call and type still exists), both at once, with the warnings of the project's build as errors.
Building, linking and running them: docs/realtime.md."""

import pathlib
import shutil
import subprocess
import sysconfig

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES = ("walk_replay", "walk_mujoco")


def _compile_commands():
    cxx = shutil.which("c++") or shutil.which("g++")
    assert cxx, "no C++ compiler on PATH (the package build needs one too)"
    prefix = pathlib.Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    import mujoco

    mj = pathlib.Path(mujoco.__file__).parent / "include"
    assert (prefix / "include" / "eigen3").is_dir(), prefix
    assert (mj / "mujoco" / "mujoco.h").is_file(), mj
    flags = ["-std=c++17", "-fsyntax-only", "-Wall", "-Wextra", "-Werror", f"-I{ROOT / 'cpp' / 'include'}",
             f"-isystem{prefix / 'include'}", f"-isystem{prefix / 'include' / 'eigen3'}", f"-isystem{mj}"]
    return {name: [cxx, *flags, str(ROOT / "cpp" / "examples" / f"{name}.cpp")] for name in EXAMPLES}


def test_the_cpp_examples_compile_against_the_current_headers():
    procs = {n: subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for n, c in _compile_commands().items()}
    errors = {}
    for name, p in procs.items():
        out, _ = p.communicate(timeout=600)
        if p.returncode != 0:
            errors[name] = out[-3000:]
    assert not errors, errors


def test_a_call_the_headers_lack_fails_to_compile(tmp_path):
    """Negative control: the same command on a copy of walk_replay.cpp that calls a method the API does not have."""
    cmd = _compile_commands()["walk_replay"]
    src = (ROOT / "cpp" / "examples" / "walk_replay.cpp").read_text()
    bad = tmp_path / "walk_replay.cpp"
    marker = "Walk w = buildWalk(b);"
    assert marker in src
    bad.write_text(src.replace(marker, marker + " w.no_such_member_of_the_api();"))
    shutil.copy(ROOT / "cpp" / "examples" / "walk_bundle.hpp", tmp_path / "walk_bundle.hpp")
    r = subprocess.run([*cmd[:-1], str(bad)], capture_output=True, text=True, timeout=600)
    assert r.returncode != 0 and "no_such_member_of_the_api" in r.stderr
