"""Write a set of output files all-or-nothing into a directory.

Files are first written into a fresh staging directory beside the target, then moved in;
if anything fails before the move, the target is left as it was.
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable, Mapping


def write_all(directory: Path, writers: Mapping[str, Callable[[Path], None]]) -> list[Path]:
    """Call ``writers[name](staging_path)`` for each file, then move all into ``directory``."""
    directory = Path(directory)
    parent = directory.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{directory.name}.staging-", dir=parent))
    try:
        for name, write in writers.items():
            write(staging / name)
        directory.mkdir(parents=True, exist_ok=True)
        written = []
        for name in writers:
            os.replace(staging / name, directory / name)
            written.append(directory / name)
        return written
    finally:
        shutil.rmtree(staging, ignore_errors=True)
