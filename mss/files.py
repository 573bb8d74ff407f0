"""Atomic file output: a reader, or a run killed mid-write, never sees half a file or half a folder.

A folder (or recording) is built beside its target as `.NAME.partial-PID`; a process killed with
SIGKILL cannot remove its own, so the next writer to that target removes those whose process is
gone (`remove_dead_partials`). A folder that replaces an existing one moves that one aside as
`.NAME.retired-PID` for the instant between two renames; a writer killed in that instant leaves
it there, and the next writer puts it back if nothing took its place.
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


def _retired_prefix(target: Path) -> str:
    """The name of `target`'s previous folder while a new one is swapped in, without the PID."""
    return f".{target.name}.retired-"


def _dead_writers(target: Path, prefix: str) -> list[Path]:
    """The siblings of `target` named `prefix`PID whose process is gone."""
    found = []
    for sibling in target.parent.iterdir():
        pid = sibling.name[len(prefix):]
        if sibling.name.startswith(prefix) and pid.isdigit() and not process_alive(int(pid)):
            found.append(sibling)
    return found


def remove_dead_partials(target) -> None:
    """Remove the partial files and folders of `target` left by writers that were killed, and put
    back a previous folder that a killed writer had moved aside, if nothing took its place."""
    target = Path(target)
    for partial in _dead_writers(target, _partial_prefix(target)):
        if partial.is_dir() and not partial.is_symlink():
            shutil.rmtree(partial, ignore_errors=True)
        else:
            partial.unlink(missing_ok=True)
    for retired in _dead_writers(target, _retired_prefix(target)):
        if not target.exists() and not target.is_symlink():
            os.replace(retired, target)
        else:
            shutil.rmtree(retired, ignore_errors=True)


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

    Yields the temporary folder. On success it becomes `target`: a new one in one rename; an
    existing one in two (`_swap_in`), keeping the files already there that the build did not
    make, so a reader or a kill sees the old folder or the new one, never a mix. Where the
    existing folder cannot be renamed (a mount point), each file is renamed over its namesake
    instead (files of `last` after the others). On any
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
        if _swap_in(staging, target):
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


def _swap_in(staging: Path, target: Path) -> bool:
    """Make `staging` the folder `target`, carrying over (hard links) the files of `target` it
    lacks; False, with `target` untouched, where `target` cannot be renamed (a mount point) or
    is a symbolic link (its folder is written into)."""
    if target.is_symlink():
        return False
    for root, folders, files in os.walk(target):
        relative = Path(root).relative_to(target)
        if (staging / relative).exists() and not (staging / relative).is_dir():
            folders.clear()
            continue  # the build made a file where the old folder had a folder: the build wins
        (staging / relative).mkdir(exist_ok=True)
        for name in files + [f for f in folders if (Path(root) / f).is_symlink()]:
            source, copy = Path(root) / name, staging / relative / name
            if copy.exists() or copy.is_symlink():
                continue  # made by the build
            if source.is_symlink():
                os.symlink(os.readlink(source), copy)
            else:
                try:
                    os.link(source, copy)
                except OSError:  # a file system without hard links
                    shutil.copy2(source, copy)
    retired = target.with_name(f"{_retired_prefix(target)}{os.getpid()}")
    try:
        os.replace(target, retired)
    except OSError:
        return False
    try:
        os.replace(staging, target)
    except BaseException:
        os.replace(retired, target)
        raise
    shutil.rmtree(retired, ignore_errors=True)
    return True
