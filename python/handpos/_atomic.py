"""Atomic file writes: write to a temporary file in the target folder, then ``os.replace``.

An interrupted write (Ctrl-C, a full disk, a crash) leaves the target either as it was or
complete, never truncated, and removes its temporary file when Python gets the chance to. A
killed process (SIGKILL, power loss) gets no chance: its temporary file ``.NAME.<12 hex>.tmp``
stays behind, never under the target's name, and :func:`remove_stale_temps` clears it later.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO, Any

__all__ = [
    "atomic_open",
    "atomic_write_bytes",
    "atomic_write_text",
    "remove_stale_temps",
    "temp_target",
    "TEMP_SUFFIX",
]

TEMP_SUFFIX = ".tmp"
_TOKEN_BYTES = 6
_TEMP_NAME = re.compile(
    r"\.(?P<target>.+)\.[0-9a-f]{%d}%s" % (2 * _TOKEN_BYTES, re.escape(TEMP_SUFFIX))
)


def temp_target(name: str) -> str | None:
    """The target name a temporary file of this module was made for, from its name
    (``.trajectory.csv.0123456789ab.tmp`` -> ``trajectory.csv``), else None."""
    match = _TEMP_NAME.fullmatch(name)
    return match.group("target") if match else None


def remove_stale_temps(folder: str | os.PathLike[str], targets: Iterable[str]) -> list[Path]:
    """Remove the temporary files that writes of ``targets`` into ``folder`` left behind
    because their process was killed; returns what was removed.

    Call it only when nothing else is writing these targets into the folder: a write in
    progress would lose its temporary file and fail with an OSError instead of completing
    (two runs writing one folder at once race for the result anyway)."""
    wanted = set(targets)
    removed = []
    with contextlib.suppress(FileNotFoundError):
        for entry in os.scandir(folder):
            if temp_target(entry.name) in wanted and entry.is_file(follow_symlinks=False):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
                    removed.append(Path(entry.path))
    return removed


def _create_temp(target: Path) -> tuple[int, Path]:
    """Create an exclusive temporary file next to ``target``; the umask applies as for open()."""
    while True:
        temp = target.with_name(f".{target.name}.{secrets.token_hex(_TOKEN_BYTES)}{TEMP_SUFFIX}")
        try:
            fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:  # pragma: no cover - 48 random bits
            continue
        return fd, temp


@contextlib.contextmanager
def _atomic_file(path: str | os.PathLike[str], text: bool) -> Iterator[IO[Any]]:
    """A temporary file next to ``path`` that replaces it only if the block succeeds (flushed
    and fsynced first, so that a crash after the rename cannot leave a short file)."""
    target = Path(path)
    fd, temp = _create_temp(target)
    try:
        handle: IO[Any] = (
            os.fdopen(fd, "w", encoding="utf-8", newline="\n") if text else os.fdopen(fd, "wb")
        )
        with handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise


def atomic_open(path: str | os.PathLike[str]) -> contextlib.AbstractContextManager[IO[str]]:
    """Open ``path`` for writing UTF-8 text atomically; it appears only if the block succeeds."""
    return _atomic_file(path, text=True)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with _atomic_file(path, text=False) as handle:
        handle.write(data)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))
