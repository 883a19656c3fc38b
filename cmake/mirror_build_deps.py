"""Mirror the build dependencies' headers into a stable folder of the build tree (see CMakeLists.txt).

    python mirror_build_deps.py KEY DEST SRC_NAME=SRC_DIR [SRC_NAME=SRC_DIR ...]

pip builds every install in a new isolated environment: a new temporary folder whose files are all
written anew. Compiled against it directly, each ``pip install`` recompiles everything (new include
paths, newer headers). This script copies each SRC_DIR to DEST/SRC_NAME once, as hard links where the
file system allows (instant, no extra space; a link keeps the file's time and survives the deletion of
the temporary environment), else as copies. KEY names the wheels the sources come from (names and
versions): the mirror is rebuilt only when KEY changes, so the files keep their times and paths and the
second install finds every object up to date. Prints nothing; exit code 0 on success.
"""

import os
import shutil
import sys
from pathlib import Path


def link_or_copy(src: str, dst: str) -> None:
    try:
        os.link(src, dst)
    except OSError:  # another file system, or links not allowed
        shutil.copy2(src, dst)


def main(argv: list[str]) -> int:
    key, dest, sources = argv[0], Path(argv[1]), argv[2:]
    stamp = dest / "KEY"
    if stamp.is_file() and stamp.read_text() == key:
        return 0
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    for item in sources:
        name, _, src = item.partition("=")
        shutil.copytree(src, dest / name, symlinks=True, copy_function=link_or_copy,
                        ignore=shutil.ignore_patterns("__pycache__"))
    stamp.write_text(key)  # last: an interrupted mirror is rebuilt next time
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
