"""Atomic file output: a reader, or a run killed mid-write, never sees half a file or half a folder.

A folder (or recording) is built beside its target as `.NAME.partial-PID`; a process killed with
SIGKILL cannot remove its own, so the next writer to that target removes those whose process is
gone (`remove_dead_partials`).
"""

import errno
import os
import shutil
from contextlib import contextmanager
from pathlib import Path


def process_alive(pid: int) -> bool:
    """Whether process `pid` of this host exists (another user's counts as alive)."""
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):  # no such process; a number no process can have
        return False
    except PermissionError:
        return True
    return True


def _partial_prefix(target: Path) -> str:
    """The name of `target`'s partial files and folders, without the writer's PID."""
    return f".{target.name}.partial-"


def partial_path(target) -> Path:
    """Where this process builds `target` before renaming it into place."""
    target = Path(target)
    return target.with_name(f"{_partial_prefix(target)}{os.getpid()}")


def remove_dead_partials(target) -> None:
    """Remove the partial files and folders of `target` left by writers that were killed."""
    target = Path(target)
    prefix = _partial_prefix(target)
    for partial in target.parent.iterdir():
        pid = partial.name[len(prefix):]
        if not partial.name.startswith(prefix) or not pid.isdigit() or process_alive(int(pid)):
            continue  # not one of ours, or its writer is still at work
        if partial.is_dir() and not partial.is_symlink():
            shutil.rmtree(partial, ignore_errors=True)
        else:
            partial.unlink(missing_ok=True)


def write_atomic(path, content: bytes) -> None:
    """Write `content` to `path` through a temporary file in the same folder and a rename."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        temporary.write_bytes(content)
        os.replace(temporary, path)
    except OSError as error:  # a full disk names no file, or the temporary one: name the target
        if error.filename in (None, str(temporary)):
            error.filename = str(path)
        raise
    finally:
        temporary.unlink(missing_ok=True)


def write_text_atomic(path, text: str) -> None:
    write_atomic(path, text.encode("utf-8"))


def check_creatable(path) -> None:
    """Refuse, before any work, a folder that cannot be made or written: its nearest existing
    ancestor must be a writable folder (`OSError` naming that ancestor)."""
    path = Path(path)
    ancestor = path
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if ancestor != path and not ancestor.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, f"a file, so '{path}' cannot be made under it", str(ancestor))
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise PermissionError(errno.EACCES, "folder is not writable", str(ancestor))


@contextmanager
def staged_folder(target, last: tuple[str, ...] = ()):
    """Build a folder's files in a temporary sibling, then swap them into `target`.

    Yields the temporary folder. On success a new `target` is the renamed folder (one atomic
    step); into an existing one each file is renamed over its namesake (files of `last` after
    the others), and files already there that the build did not make are left alone. On any
    failure (a full disk, Ctrl-C) the temporary folder is removed, and `target` and its missing
    parents are as they were; the temporary folders of killed writers to `target` are removed.
    """
    target = Path(target)
    missing = target.parent
    while not missing.parent.exists() and missing != missing.parent:
        missing = missing.parent
    created = None if missing.exists() else missing
    staging = partial_path(target)
    try:
        if target.parent.is_dir():
            remove_dead_partials(target)
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)
        yield staging
        if not target.exists():
            os.replace(staging, target)
            return
        files = sorted(p.relative_to(staging) for p in staging.rglob("*") if not p.is_dir())
        for relative in sorted(files, key=lambda r: str(r) in last):
            (target / relative).parent.mkdir(parents=True, exist_ok=True)
            os.replace(staging / relative, target / relative)
    except BaseException as error:
        if created is not None:
            shutil.rmtree(created, ignore_errors=True)
        if isinstance(error, OSError) and isinstance(error.filename, str) and error.filename.startswith(str(staging)):
            error.filename = str(target) + error.filename[len(str(staging)):]  # the file as it would be in place
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
