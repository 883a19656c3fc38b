"""The C++ examples (cpp/examples: walk_replay, walk_mujoco) still compile against the C++ API's headers, and
walk_replay links against the C++ API's libraries and reproduces the Python API's torques.

They are built only with -DLOCOQP_BUILD_EXAMPLES=ON, so an API change (e.g. of the walk bundle's controller set-up)
could break them unseen. Here each one is compiled with -fsyntax-only (no code generation: the cheapest check
that every call and type still exists), both at once, with the warnings of the project's build as errors. Then
walk_replay is compiled and linked as docs/realtime.md says (without CMake) against the installed static libraries,
and replays 300 ticks of a Talos walk recorded through the Python API (cpp/examples/export_walk.py)."""

import pathlib
import re
import shutil
import struct
import subprocess
import sys
import sysconfig

import numpy as np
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


# ------------------------------------------------------------------ linked and run
REPLAY_TICKS = 300  # 0.3 s of a Talos walk: the weight shift onto the first stance foot
REPLAY_TOLERANCE_NM = 1e-6  # the same controller in C++ as in Python: the torques agree to rounding


def _cpp_api():
    """(include dir, lib dir) of locoqp's C++ API that matches the imported package: a wheel's locoqp/cpp (what the
    README's test command installs), or the development build whose output folder is the package (its headers are
    this tree's). None when neither has the static libraries."""
    import locoqp

    pkg = pathlib.Path(locoqp.__file__).resolve().parent
    if (pkg / "cpp" / "lib" / "liblocoqp_control.a").is_file():
        return pkg / "cpp" / "include", pkg / "cpp" / "lib"
    for cache in sorted((ROOT / "build").glob("*/CMakeCache.txt")):
        lib = cache.parent / "liblocoqp_control.a"
        if lib.is_file() and f"LOCOQP_DEV_OUTPUT_DIR:PATH={pkg}\n" in cache.read_text():
            return ROOT / "cpp" / "include", cache.parent
    return None


@pytest.fixture(scope="module")
def walk_replay(tmp_path_factory):
    """walk_replay compiled and linked against the C++ API's static libraries and Pinocchio (docs/realtime.md)."""
    api = _cpp_api()
    if api is None:
        pytest.skip("no static libraries of locoqp's C++ API beside the imported package (install the package, or "
                    "build the development tree's locoqp_control target)")
    include, lib = api
    cmd = _compile_commands()["walk_replay"]
    prefix = pathlib.Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    exe = tmp_path_factory.mktemp("walk_replay") / "walk_replay"
    flags = [f for f in cmd[1:-1] if f != "-fsyntax-only" and not f.startswith("-I")]
    link = [cmd[0], "-O1", *flags, f"-I{include}", str(ROOT / "cpp" / "examples" / "walk_replay.cpp"), "-o", str(exe),
            *(str(lib / f"liblocoqp_{n}.a") for n in ("control", "planning", "solver")), f"-L{prefix / 'lib'}",
            "-lpinocchio_default", "-lpinocchio_parsers", f"-Wl,-rpath,{prefix / 'lib'}"]
    r = subprocess.run(link, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return exe


@pytest.fixture(scope="module")
def talos_bundle(tmp_path_factory):
    """A walk bundle (cpp/examples/export_walk.py) of the first REPLAY_TICKS ticks of a Talos walk in MuJoCo."""
    sys.path.insert(0, str(ROOT / "cpp" / "examples"))
    try:
        import export_walk
    finally:
        sys.path.remove(str(ROOT / "cpp" / "examples"))
    out = tmp_path_factory.mktemp("bundle") / "talos_walk.bin"
    export_walk.export("talos", 2, str(out), duration_s=REPLAY_TICKS * 1e-3)
    return out


def _replay(exe, bundle) -> dict:
    r = subprocess.run([str(exe), str(bundle)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    ticks = re.search(r"walk_replay: (\d+) ticks", r.stdout)
    diff = re.search(r"max \|tau - tau_recorded\| = (\S+) N m, fallback ticks (\d+)", r.stdout)
    assert ticks and diff, r.stdout
    return {"ticks": int(ticks.group(1)), "max_diff_Nm": float(diff.group(1)), "fallbacks": int(diff.group(2))}


def test_walk_replay_links_runs_and_gives_the_python_controllers_torques(walk_replay, talos_bundle):
    out = _replay(walk_replay, talos_bundle)
    assert out["ticks"] == REPLAY_TICKS
    assert out["fallbacks"] == 0
    assert out["max_diff_Nm"] <= REPLAY_TOLERANCE_NM, out


def _rewrite_bundle(src, dst, name, scale) -> None:
    """A copy of a walk bundle (named float64 matrices and strings, export_walk._write) with matrix ``name`` scaled."""
    data = pathlib.Path(src).read_bytes()
    out, i = bytearray(data[:12]), 12  # the magic line
    while i < len(data):
        (n,) = struct.unpack_from("<I", data, i)
        key = data[i + 4:i + 4 + n].decode()
        kind, rows, cols = struct.unpack_from("<BQQ", data, i + 4 + n)
        head_end = i + 4 + n + 17
        size = rows * cols * (1 if kind == 1 else 8)
        body = data[head_end:head_end + size]
        if key == name:
            body = (np.frombuffer(body, dtype="<f8") * scale).astype("<f8").tobytes()
        out += data[i:head_end] + body
        i = head_end + size
    pathlib.Path(dst).write_bytes(bytes(out))


def test_walk_replay_with_other_gains_than_the_recording_differs(walk_replay, talos_bundle, tmp_path):
    """Negative control: the posture gains of the bundle's C++ controller 1.5 x those the torques were recorded with
    (the rewrite with factor 1 replays exactly: the rewrite itself changes nothing else)."""
    same = tmp_path / "same_gains.bin"
    _rewrite_bundle(talos_bundle, same, "wbc.kp", 1.0)
    assert _replay(walk_replay, same)["max_diff_Nm"] <= REPLAY_TOLERANCE_NM
    bad = tmp_path / "other_gains.bin"
    _rewrite_bundle(talos_bundle, bad, "wbc.kp", 1.5)
    out = _replay(walk_replay, bad)
    assert out["ticks"] == REPLAY_TICKS
    assert out["max_diff_Nm"] > 1e3 * REPLAY_TOLERANCE_NM, out
