"""All the files one run writes, checked before the work and renamed into place together after it.

A verb declares every output path first (:meth:`OutputSet.add`), which checks
that the place can really be written *now*, before minutes of computation: the
folder exists and is a folder, the target is not a folder, an existing target
can be replaced (not immutable, not on a read-only file system) and a file can
be created beside it.  Permission bits alone do not decide this (root ignores
them), so the check creates the very temporary file the output will be
written to and probes an existing target by opening it for writing without
changing it; what the kernel refuses is what is reported.

The verb then writes each output to the temporary :meth:`OutputSet.add`
returned (a hidden file beside the target, with the target's suffix so that
format-sniffing writers such as matplotlib keep working).  On a clean exit of
the ``with`` block every temporary is renamed onto its target; should one
rename fail, the targets already replaced get their earlier content back (kept
as a hard link until all renames are done).  On any failure only the
temporaries are removed: a user's earlier file is never deleted or changed.

Every problem is a :class:`~factorwind.errors.OutputError` naming the path,
the option that gave it and the reason, for the CLI's one line and exit 2.
"""

from __future__ import annotations

import errno
import os
import secrets
from pathlib import Path
from types import TracebackType

from factorwind.errors import FactorwindError, OutputError

_REASONS = {
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted (an immutable or append-only file or folder? see lsattr)",
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.ENAMETOOLONG: "file name too long",
    errno.EISDIR: "it is a folder",
}


def reason(exc: OSError) -> str:
    """The kernel's refusal in words a user can act on."""
    return _REASONS.get(exc.errno, exc.strerror or str(exc))


def _where(path: Path, option: str | None) -> str:
    return f"{path}: cannot write" + (f" ({option})" if option else "")


def _temp_beside(path: Path, tag: str) -> Path:
    return path.parent / f".{path.stem}.{os.getpid()}.{secrets.token_hex(4)}.{tag}{path.suffix}"


def check_folder(folder: Path, path: Path, option: str | None) -> None:
    """One line when ``folder`` (the place of ``path``) is missing or is not a folder."""
    if folder.is_dir():
        return
    # walk up to the part that is wrong: a missing folder, or a file where a folder should be
    part = folder
    while not part.exists() and part != part.parent:
        part = part.parent
    if part.exists() and not part.is_dir():
        raise OutputError(f"{_where(path, option)}: {part} is a file, not a folder")
    raise OutputError(f"{_where(path, option)}: folder {folder} does not exist")


class OutputSet:
    """The outputs of one run: ``with OutputSet() as outs: tmp = outs.add(path, "-o"); write(tmp)``."""

    def __init__(self) -> None:
        self._targets: list[tuple[Path, Path, str | None]] = []  # (target, temporary, option)

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.commit()
            return
        targets = self._targets
        self.discard()
        if isinstance(exc, OSError):
            translated = _translate(exc, targets)
            if translated is not None:
                raise translated from None
        if isinstance(exc, FactorwindError):
            # writers name the file they were handed; the user knows the target's name
            text = str(exc)
            for target, tmp, _ in targets:
                text = text.replace(str(tmp), str(target))
            if text != str(exc):
                raise type(exc)(text) from None

    # ------------------------------------------------------------ declaring

    def add(self, path: str | os.PathLike, option: str | None = None) -> Path:
        """Declare ``path`` (given by ``option``), check it can be written now; returns the temporary to write."""
        target = Path(path)
        where = _where(target, option)
        for other, _, other_option in self._targets:
            if _same(other, target):
                raise OutputError(f"{where}: {other_option or 'another output'} writes the same file")
        check_folder(target.parent, target, option)
        if target.is_dir():
            raise OutputError(f"{where}: it is a folder")
        if target.exists():
            try:  # opening for writing without truncating changes nothing, yet meets an immutable file
                os.close(os.open(target, os.O_WRONLY))
            except OSError as exc:
                if exc.errno != errno.EACCES:  # a read-only mode is no obstacle: the rename replaces the file
                    raise OutputError(f"{where}: {reason(exc)}") from None
        tmp = _temp_beside(target, "tmp")
        try:
            with open(tmp, "xb"):
                pass
        except OSError as exc:
            raise OutputError(f"{where}: {reason(exc)}") from None
        self._targets.append((target, tmp, option))
        return tmp

    def add_folder(self, folder: str | os.PathLike, option: str | None = None) -> Path:
        """Make the output folder ``folder`` (and its parents) if missing; one line when that fails."""
        folder = Path(folder)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise OutputError(f"{_where(folder, option)}: it is a file, not a folder") from None
        except NotADirectoryError:
            check_folder(folder, folder, option)
            raise
        except OSError as exc:
            raise OutputError(f"{_where(folder, option)}: {reason(exc)}") from None
        return folder

    def drop(self, path: str | os.PathLike) -> None:
        """Withdraw a declared output that the run turned out not to produce (its temporary goes)."""
        target = Path(path)
        for item in self._targets:
            if _same(item[0], target):
                item[1].unlink(missing_ok=True)
                self._targets.remove(item)
                return
        raise KeyError(path)

    def temporary(self, path: str | os.PathLike) -> Path:
        """The temporary a declared ``path`` is written to."""
        for target, tmp, _ in self._targets:
            if _same(target, Path(path)):
                return tmp
        raise KeyError(path)

    @property
    def targets(self) -> list[Path]:
        return [t for t, _, _ in self._targets]

    # ------------------------------------------------------------ finishing

    def commit(self) -> None:
        """Rename every temporary onto its target; on a failed rename, put the replaced targets back."""
        done: list[tuple[Path, Path | None, bool]] = []  # (target, backup, existed)
        try:
            for target, tmp, option in self._targets:
                existed = target.exists()
                backup = None
                if existed:
                    backup = _temp_beside(target, "old")
                    try:
                        os.link(target, backup)
                    except OSError:
                        backup = None  # no hard links here: the rename is still atomic on its own
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    if backup is not None:
                        backup.unlink(missing_ok=True)
                    raise OutputError(f"{_where(target, option)}: {reason(exc)}") from None
                done.append((target, backup, existed))
        except BaseException:
            for target, backup, existed in reversed(done):
                if backup is not None:
                    os.replace(backup, target)
                elif not existed:
                    target.unlink(missing_ok=True)  # ours: it did not exist before this run
            self.discard()
            raise
        for _, backup, _ in done:
            if backup is not None:
                backup.unlink(missing_ok=True)
        self._targets = []

    def discard(self) -> None:
        """Remove the temporaries, and only them."""
        for _, tmp, _ in self._targets:
            tmp.unlink(missing_ok=True)
        self._targets = []


def _translate(exc: OSError, targets) -> OutputError | None:
    """The one line for an OSError met while writing a temporary of ``targets`` (None: not an output's)."""
    if exc.filename is None:
        return None
    name = Path(exc.filename)
    for target, tmp, option in targets:
        # the temporary itself, or a writer's own temporary beside it
        beside = name.parent == tmp.parent and (tmp.name in name.name or name.name.startswith(f".{target.name}."))
        if name == tmp or beside:
            return OutputError(f"{_where(target, option)}: {reason(exc)}")
    return None


def _same(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve()
    except OSError:
        return a == b
