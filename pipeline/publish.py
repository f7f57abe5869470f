"""Publishing a folder as one unit: an asset or a world is old or new, never a mix.

A published name (OUT/creatures/lizard, OUT/world) is a relative symbolic link to a complete,
validated version folder beside it:

    OUT/creatures/lizard -> .lizard.versions/3f2a9c0d1e4b5a69
    OUT/creatures/.lizard.versions/
        3f2a9c0d1e4b5a69/          the live version (named by the digest of its files)
        3f2a9c0d1e4b5a69.keys      the keys of the builds that published it (up_to_date)
        staging-<host>-<pid>-<n>/  a build in progress
        lock                       held while a version is swapped in

A build writes everything into its staging folder, validates it there, renames it to its
version name and then swaps the link with one `os.replace`, which is atomic on every POSIX
file system, NFS included. A reader that opens the name sees one whole version. A run killed
at any moment leaves either the old link or the new one, both pointing at complete folders;
the next publish of that name removes staging folders whose process is gone and versions
that are no longer live. Hidden folders (`.<name>.versions`) are never validated or listed.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import itertools
import os
import shutil
import socket
import time
from collections.abc import Iterator
from pathlib import Path

from bestiary.fileio import write_text_atomic

STALE_SECONDS = 24 * 3600    # a staging folder of another host this old is abandoned
_counter = itertools.count()


def versions_dir(target: Path) -> Path:
    """The hidden folder that holds `target`'s versions and staging folders."""
    target = Path(target)
    return target.parent / f".{target.name}.versions"


def published_name(version: Path) -> Path:
    """The published name a version folder belongs to (the inverse of versions_dir)."""
    version = Path(version)
    return version.parent.parent / version.parent.name.removeprefix(".").removesuffix(
        ".versions")


def live_version(target: Path) -> Path | None:
    """The version folder `target` points at now (None when nothing is published)."""
    target = Path(target)
    if target.is_symlink():
        resolved = target.parent / os.readlink(target)
        return resolved.resolve() if resolved.is_dir() else None
    return target.resolve() if target.is_dir() else None


@contextlib.contextmanager
def locked(target: Path) -> Iterator[None]:
    """Hold `target`'s publish lock (an advisory flock, which NFSv4 honours too)."""
    folder = versions_dir(target)
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "lock", "a+b") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _unique() -> str:
    return f"{socket.gethostname()}-{os.getpid()}-{next(_counter)}"


def _owner(suffix: str) -> tuple[str, int] | None:
    """(host, pid) from the `<host>-<pid>-<n>` that `_unique` made, or None."""
    head, _, _count = suffix.rpartition("-")
    host, _, pid = head.rpartition("-")
    return (host, int(pid)) if host and pid.isdigit() else None


def _gone(owner: tuple[str, int] | None, mtime: float) -> bool:
    """Whether the process that made a leftover is gone: dead on this host, or the leftover
    untouched for a day (another host's, or a pid this host has since reused)."""
    if owner is None:
        return True
    host, pid = owner
    if host == socket.gethostname() and pid != os.getpid():
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        except PermissionError:   # alive, another user's
            pass
    elif host == socket.gethostname():
        return False              # this very process
    return time.time() - mtime > STALE_SECONDS


def remove_leftovers(target: Path) -> list[Path]:
    """Remove what dead runs left of `target`: staging folders, half-made links, and the
    pre-0.4 `.<name>.staging-<pid>` folders beside it; returns what was removed."""
    target = Path(target)
    folder = versions_dir(target)
    legacy = f".{target.name}.staging-"
    link = f".{target.name}.link-"
    candidates = [p for p in folder.iterdir() if p.name.startswith("staging-")] \
        if folder.is_dir() else []
    if target.parent.is_dir():
        candidates += [p for p in target.parent.iterdir()
                       if p.name.startswith((legacy, link))]
    removed = []
    for path in candidates:
        try:
            mtime = path.lstat().st_mtime
        except FileNotFoundError:
            continue
        if path.name.startswith(legacy):      # .<name>.staging-<pid>, this host's
            pid = path.name.removeprefix(legacy)
            owner = (socket.gethostname(), int(pid)) if pid.isdigit() else None
        else:
            owner = _owner(path.name.removeprefix("staging-").removeprefix(link))
        if _gone(owner, mtime):
            _remove(path)
            removed.append(path)
    return removed


def _remove(path: Path) -> None:
    if path.is_symlink() or path.is_file():
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
    else:
        shutil.rmtree(path, ignore_errors=True)


class Publication:
    """Stage a folder that replaces `target` as one unit.

        with Publication(out / "creatures" / name) as pub:
            ... write everything under pub.staging, validate it there ...
            pub.commit()

    Leaving the block without `commit()` (an error, a refusal, Ctrl-C) removes the staging
    folder and leaves `target` as it was."""

    def __init__(self, target: Path):
        self.target = Path(target).absolute()
        self.staging = versions_dir(self.target) / f"staging-{_unique()}"
        self.version: Path | None = None

    def __enter__(self) -> Publication:
        remove_leftovers(self.target)
        try:
            self.staging.mkdir(parents=True)
        except OSError as exc:   # name the file in the way, or the folder asked for
            blocking = [p for p in self.staging.parents if p.exists() and not p.is_dir()]
            exc.filename = str(blocking[0] if blocking else self.target)
            raise
        return self

    def __exit__(self, *exc) -> None:
        if self.staging.exists():
            shutil.rmtree(self.staging, ignore_errors=True)

    def commit(self, key: str = "") -> Path:
        """Swap the staged folder in; returns the version folder now live. `key`, the key
        of everything that made it (see `up_to_date`), is recorded beside the version."""
        try:
            return self._swap_in(key)
        except OSError as exc:   # name what the user asked for, not the hidden version
            exc.filename = str(self.target)
            raise

    def _swap_in(self, key: str) -> Path:
        from bestiary.cache import tree_digest

        digest = tree_digest(self.staging)[:16]
        folder = versions_dir(self.target)
        with locked(self.target):
            live = live_version(self.target)
            version = folder / digest
            if version == live and tree_digest(version)[:16] == digest:
                shutil.rmtree(self.staging, ignore_errors=True)   # already published
            else:
                if version == live:   # the live copy was edited by hand: publish beside it
                    version = folder / f"{digest}-{_unique()}"
                elif version.exists():
                    _remove(version)   # left by a run killed before its swap
                os.rename(self.staging, version)
                _point(self.target, version)
            _record_key(version, key)
            for other in folder.iterdir():   # versions nobody can reach any more
                if other != version and other.is_dir() and not other.name.startswith("staging-"):
                    _remove(other)
                elif other.suffix == KEYS_SUFFIX and other.stem != version.name:
                    _remove(other)
        self.version = version
        return version


# beside each version folder: the keys of the builds that published it, a line each
KEYS_SUFFIX = ".keys"


def _keys_record(version: Path) -> Path:
    return version.parent / f"{version.name}{KEYS_SUFFIX}"


def _record_key(version: Path, key: str) -> None:
    """Add `key` to the version's record (under the publish lock)."""
    record = _keys_record(version)
    known = record.read_text(encoding="utf-8").split() if record.is_file() else []
    if key and key not in known:
        write_text_atomic(record, "".join(f"{k}\n" for k in [*known, key][-MAX_KEYS:]))


MAX_KEYS = 16     # configs that publish the same bytes; the oldest drop out


def up_to_date(target: Path, key: str) -> Path | None:
    """The live version of `target` when a build with `key` published it and its files are
    still the bytes it published (their digest is the version's name), else None. A build
    whose key names everything that shapes its output (inputs, configs, code identity)
    need not run again then: what is published is what it would publish, validated then.
    Reads every byte of the version (about 0.3 s per 100 MB)."""
    from bestiary.cache import tree_digest

    version = live_version(target)
    if version is None or not key:
        return None
    try:
        known = _keys_record(version).read_text(encoding="utf-8").split()
    except OSError:
        return None
    if key not in known or tree_digest(version)[:16] != version.name.partition("-")[0]:
        return None
    return version


def _point(target: Path, version: Path) -> None:
    """Make `target` a relative link to `version`, replacing the old link in one step."""
    relative = os.path.relpath(version, target.parent)
    link = target.parent / f".{target.name}.link-{_unique()}"
    try:
        os.symlink(relative, link)
    except OSError as exc:
        if exc.errno in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP):
            raise OSError(exc.errno, f"{target.parent} cannot hold symbolic links, which "
                          f"bestiary publishes through") from exc
        raise
    if target.is_dir() and not target.is_symlink():
        # a folder published before versioning (bestiary < 0.4): move it aside once
        os.rename(target, versions_dir(target) / f"legacy-{_unique()}")
    os.replace(link, target)


def publish_tree(source: Path, target: Path) -> Path:
    """Publish a copy of the folder `source` as `target` (hard links where the file system
    allows, copies elsewhere); returns the live version folder."""
    with Publication(target) as pub:
        link_tree(source, pub.staging)
        return pub.commit()


def link_tree(source: Path, destination: Path) -> None:
    """Recreate the files of `source` under `destination` as hard links (copies across file
    systems). Safe for immutable published versions: bestiary never edits a file in place."""
    for folder, _, names in os.walk(source):
        relative = Path(folder).relative_to(source)
        (destination / relative).mkdir(parents=True, exist_ok=True)
        for name in names:
            src, dst = Path(folder) / name, destination / relative / name
            try:
                os.link(src, dst)
            except OSError:
                shutil.copy2(src, dst)


# hidden folders that are part of what is published: asset browsers' thumbnails
PUBLISHED_HIDDEN = (".thumbs",)


def walk_files(root: Path) -> Iterator[Path]:
    """Every file under `root`, following the published links and skipping hidden files and
    folders (staging and version folders among them) but for thumbnails (`.thumbs`), in
    sorted order."""
    root = Path(root)
    for folder, dirs, names in os.walk(root, followlinks=True):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") or d in PUBLISHED_HIDDEN)
        for name in sorted(names):
            if not name.startswith("."):
                yield Path(folder) / name
