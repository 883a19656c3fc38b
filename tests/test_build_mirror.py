"""cmake/mirror_build_deps.py, which lets a second `pip install` reuse the first one's objects: the mirror
of the build dependencies' headers is made once per key (the build environment's wheels) and then kept,
file times and all, while the (temporary) sources change; a new key rebuilds it."""

import os
import subprocess
import sys
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "cmake" / "mirror_build_deps.py"


def mirror(key, dest, **sources):
    subprocess.run([sys.executable, str(SCRIPT), key, str(dest), *(f"{k}={v}" for k, v in sources.items())], check=True)


def make_env(root: Path, text: str) -> Path:
    """A stand-in for one isolated build environment: a header, written now."""
    (root / "include" / "pkg").mkdir(parents=True)
    (root / "include" / "pkg" / "a.hpp").write_text(text)
    return root / "include"


def test_same_key_keeps_the_mirror_and_its_file_times(tmp_path):
    dest = tmp_path / "build" / "deps"
    mirror("pin-4.1.0", dest, include=make_env(tmp_path / "env1", "// v1"))
    header = dest / "include" / "pkg" / "a.hpp"
    os.utime(header, (1_000_000, 1_000_000))  # an old time, as the objects built against it see it
    # The next install: a new temporary environment, same wheels, every file written anew.
    mirror("pin-4.1.0", dest, include=make_env(tmp_path / "env2", "// v1"))
    assert header.stat().st_mtime == 1_000_000
    assert header.read_text() == "// v1"


def test_new_key_rebuilds_the_mirror(tmp_path):
    dest = tmp_path / "deps"
    mirror("pin-4.1.0", dest, include=make_env(tmp_path / "env1", "// v1"))
    mirror("pin-4.2.0", dest, include=make_env(tmp_path / "env2", "// v2"))
    assert (dest / "include" / "pkg" / "a.hpp").read_text() == "// v2"
    assert (dest / "KEY").read_text() == "pin-4.2.0"


def test_mirror_survives_the_deletion_of_its_source(tmp_path):
    """pip deletes the isolated environment after the build: the mirror (links or copies) stays readable."""
    env = tmp_path / "env1"
    dest = tmp_path / "deps"
    mirror("k", dest, include=make_env(env, "// v1"))
    for p in sorted(env.rglob("*"), reverse=True):
        p.unlink() if p.is_file() else p.rmdir()
    assert (dest / "include" / "pkg" / "a.hpp").read_text() == "// v1"


STASH = SCRIPT.parent / "object_stash.py"


def stash(mode, cmakefiles, store):
    subprocess.run([sys.executable, str(STASH), mode, str(cmakefiles), str(store)], check=True)


def test_objects_wiped_by_a_new_environment_come_back_with_their_times(tmp_path):
    """scikit-build-core deletes CMakeFiles/ in each new isolated environment; the stash puts the objects back
    as they were (same time: Ninja then finds them up to date), and never over an object built since."""
    cmakefiles, store = tmp_path / "CMakeFiles", tmp_path / "object-stash"
    obj = cmakefiles / "locoqp_solver.dir" / "cpp" / "src" / "qp_solver.cpp.o"
    obj.parent.mkdir(parents=True)
    obj.write_bytes(b"object v1")
    os.utime(obj, (1_000_000, 1_000_000))
    stash("stash", cmakefiles, store)
    for p in sorted(cmakefiles.rglob("*"), reverse=True):  # the wipe
        p.unlink() if p.is_file() else p.rmdir()
    stash("restore", cmakefiles, store)
    assert obj.read_bytes() == b"object v1" and obj.stat().st_mtime == 1_000_000
    obj.unlink()
    obj.write_bytes(b"object v2")  # rebuilt since: restore keeps it, stash takes it
    stash("restore", cmakefiles, store)
    assert obj.read_bytes() == b"object v2"
    stash("stash", cmakefiles, store)
    assert (store / obj.relative_to(cmakefiles)).read_bytes() == b"object v2"
