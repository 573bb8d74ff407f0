"""Atomic file output: a reader, or a run killed mid-write, never sees half a file."""

import os
from pathlib import Path


def write_atomic(path, content: bytes) -> None:
    """Write `content` to `path` through a temporary file in the same folder and a rename."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        temporary.write_bytes(content)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def write_text_atomic(path, text: str) -> None:
    write_atomic(path, text.encode("utf-8"))
