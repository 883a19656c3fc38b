"""Fetches DAQP's C sources for the C++ harness from the released daqp package (its sdist), with pip.

    python bench/cpp/fetch_sources.py [--dest build/bench-deps]

Unpacks ``daqp-<version>/`` to ``DEST/daqp`` (CMake's default LQBENCH_DAQP_SOURCE_DIR is
``build/bench-deps/daqp/csrc``). The version is the one installed in this environment, so that the C
harness and the Python table run the same DAQP.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tarfile
import tempfile
from importlib import metadata
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dest", default=str(Path(__file__).resolve().parents[2] / "build" / "bench-deps"))
    args = ap.parse_args(argv)
    version = metadata.version("daqp")
    dest = Path(args.dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "--no-binary", "daqp",
                        f"daqp=={version}", "-d", tmp], check=True)
        (sdist,) = Path(tmp).glob("daqp-*.tar.gz")
        with tarfile.open(sdist) as tf:
            tf.extractall(tmp, filter="data")
        shutil.rmtree(dest / "daqp", ignore_errors=True)
        shutil.move(str(Path(tmp) / f"daqp-{version}"), dest / "daqp")
    print(f"DAQP {version} sources in {dest / 'daqp' / 'csrc'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
