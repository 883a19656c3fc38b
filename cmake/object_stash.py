"""Keep the object files of a scikit-build-core build across pip's isolated environments.

    python object_stash.py stash   CMAKEFILES_DIR STASH_DIR   # after a build: link every *.o into the stash
    python object_stash.py restore CMAKEFILES_DIR STASH_DIR   # at configure: put back the ones missing

scikit-build-core clears the build folder's ``CMakeFiles/`` (where CMake's Ninja and Makefile generators
put the object files, ``CMakeFiles/<target>.dir/``) whenever the build runs in a new isolated environment,
i.e. on every ``pip install``; ``.ninja_log`` and ``.ninja_deps`` beside it survive. Restored with their
file times (hard links where the file system allows, else copies that keep the times), the objects are
what Ninja recorded: with the same compile lines (see LOCOQP_MIRROR_BUILD_DEPS in CMakeLists.txt) it
finds them up to date and compiles nothing. Exit code 0 on success; prints nothing.
"""

import os
import shutil
import sys
from pathlib import Path


def link_or_copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError:  # another file system, or links not allowed
        shutil.copy2(src, dst)


def objects(root: Path):
    return (p for p in root.glob("*.dir/**/*.o") if p.is_file())


def stash(cmakefiles: Path, store: Path) -> None:
    for obj in objects(cmakefiles):
        dst = store / obj.relative_to(cmakefiles)
        if dst.exists():
            if os.path.samefile(obj, dst):
                continue
            dst.unlink()
        link_or_copy(obj, dst)


def restore(cmakefiles: Path, store: Path) -> None:
    if not store.is_dir():
        return
    for obj in objects(store):
        dst = cmakefiles / obj.relative_to(store)
        if not dst.exists():
            link_or_copy(obj, dst)


def main(argv: list[str]) -> int:
    mode, cmakefiles, store = argv[0], Path(argv[1]), Path(argv[2])
    {"stash": stash, "restore": restore}[mode](cmakefiles, store)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
