"""Writing outputs whole or not at all, and naming the file when a write fails.

Every file the apps write goes through :func:`write_bytes` (or :func:`write_text`,
:func:`write_figure`, :func:`write_table`): the bytes go to a temporary file in the same
directory, are flushed to the disk, and the temporary file is renamed over the target
(``os.replace``, atomic on POSIX), so a reader sees the old file or the new one, never a
part; a full disk or a read-only directory leaves no file behind (no 0-byte ``metrics.json``),
and the failure is raised as an ``OSError`` whose ``filename`` is the target, which the
command lines refuse in one line (``error: cannot use PATH: No space left on device``).
"""

from __future__ import annotations

import io
import os
from pathlib import Path


def _open_tmp(tmp: Path):
    return open(tmp, "wb")


def _write_all(f, data: bytes) -> None:
    f.write(data)
    f.flush()
    os.fsync(f.fileno())


def write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see the module). Raises ``OSError`` naming
    ``path`` when the directory cannot take it."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with _open_tmp(tmp) as f:
            _write_all(f, data)
        os.replace(tmp, path)
    except OSError as e:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise OSError(e.errno, e.strerror or str(e), str(path)) from None
    # the rename itself must survive a power cut, or a recorded chunk could vanish
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return path  # a directory that cannot be opened (some file systems): the file is there
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
    return path


def write_text(path, text: str) -> Path:
    return write_bytes(path, text.encode())


def write_figure(fig, path, **savefig) -> Path:
    """A Matplotlib figure saved to ``path`` (its format from the suffix), atomically."""
    path = Path(path)
    buf = io.BytesIO()
    fig.savefig(buf, format=path.suffix.lstrip(".") or "png", **savefig)
    return write_bytes(path, buf.getvalue())


def write_table(df, path, **kw) -> Path:
    """A pandas table saved to ``path`` as CSV or Parquet (by the suffix), atomically."""
    path = Path(path)
    buf = io.BytesIO()
    if path.suffix == ".parquet":
        df.to_parquet(buf, **{"index": False, **kw})
    else:
        buf.write(df.to_csv(**{"index": False, **kw}).encode())
    return write_bytes(path, buf.getvalue())


# ------------------------------------------------------------------------------------------
# Checksums beside the files they seal: FILE.sha256, "<sha256>  <name>\n"


def checksum_path(path) -> Path:
    """Where the SHA-256 of ``path`` lives: ``path`` + ``.sha256`` beside it."""
    path = Path(path)
    return path.with_name(path.name + ".sha256")


def write_sealed(path, data: bytes) -> Path:
    """``data`` to ``path`` with its SHA-256 beside it (:func:`checksum_path`), both atomically;
    the checksum first, so that a file in place always has its own checksum (an old checksum
    beside a file that failed to replace it would refuse the file, never accept a wrong one)."""
    import hashlib

    path = Path(path)
    write_bytes(checksum_path(path), f"{hashlib.sha256(data).hexdigest()}  {path.name}\n"
                .encode())
    return write_bytes(path, data)


def verify(path, data: bytes, error, required: bool = True) -> None:
    """Raise ``error(message)`` unless ``data`` (the bytes of ``path``) match the checksum
    beside them; a missing checksum is refused when ``required``, else accepted."""
    import hashlib

    path = Path(path)
    sums = checksum_path(path)
    try:
        line = sums.read_text().split()
    except FileNotFoundError:
        if not required:
            return
        raise error(f"{path} has no checksum ({sums.name} is missing): it is written with "
                    "one; write it again") from None
    except (OSError, UnicodeDecodeError) as e:
        raise error(f"{sums} is damaged: not a readable checksum ({e})") from None
    if not line or len(line[0]) != 64:
        raise error(f"{sums} is damaged: expected a SHA-256 and the file name")
    if hashlib.sha256(data).hexdigest() != line[0]:
        raise error(f"{path} is damaged: it does not match its checksum in {sums.name} "
                    "(truncated or changed since it was written)")
