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
