"""Atomic file writes: nothing already written is lost if a run is killed half-way, and the temporary file
of a killed write is removed by the next write into that folder (see :func:`remove_stale_temp_files`)."""

from __future__ import annotations

import glob
import hashlib
import json
import os
import re
import socket
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

# ".<target name>.<host>-<pid>.<random>.tmp<suffix>": on the writer's own machine its pid tells a live write from
# an orphan; another machine's (cache shards built on a shared disk) is judged by age, as a pid means nothing
# outside its own machine. Files of the form without <host>- were written on this one.
_TEMP = re.compile(r"^\..+\.(?:(?P<host>[0-9a-f]{8})-)?(?P<pid>\d+)\.[A-Za-z0-9_]{8}\.tmp[^/]*$")
HOST = hashlib.sha1(socket.gethostname().encode()).hexdigest()[:8]
_OLD_TEMP = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp[^/]*$")  # written before the pid was in the name
OLD_TEMP_AGE_S = 3600.0


def first_process() -> bool:
    """Whether this process writes a run's files: DDP re-launches the training code in every rank, and only
    the first on each machine (LOCAL_RANK 0, or none set) writes."""
    return os.environ.get("LOCAL_RANK", "0") == "0"


def _file_mode() -> int:
    """The mode open() gives a new file (0o666 less the umask): mkstemp's 0600 would make atomically written
    outputs private while the others are not."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


FILE_MODE = _file_mode()


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return pid > 0
    return True


def remove_stale_temp_files(folder: Path, name: str | None = None) -> list[Path]:
    """Delete the temporary files that atomic writes into ``folder`` (of target ``name``, or of any target)
    left behind when their process was killed between write and rename: those written on this machine whose
    writer's pid is no longer running, and those of another machine (or of the older name form without a pid)
    over an hour old (a temporary file lives only while its finished contents are written). Returns them."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    pattern = f".{glob.escape(name)}.*.tmp*" if name is not None else ".*.tmp*"
    removed = []
    now = time.time()
    for p in folder.glob(pattern):
        m = _TEMP.match(p.name)
        try:
            if m is not None and m.group("host") in (None, HOST):
                stale = not _alive(int(m.group("pid")))
            elif m is not None:
                stale = now - p.stat().st_mtime > OLD_TEMP_AGE_S
            else:
                stale = _OLD_TEMP.match(p.name) is not None and now - p.stat().st_mtime > OLD_TEMP_AGE_S
            if stale and p.is_file():
                p.unlink()
                removed.append(p)
        except FileNotFoundError:  # another process cleaned it first
            continue
    return removed


def safe_name(name, what: str) -> str:
    """``name`` as one path component (a folder or file name under a configured root), or a ValueError:
    no separators, no '..', not empty, so that e.g. data.name=../../x cannot place a cache outside cache.dir."""
    text = str(name)
    if (not text or text in (".", "..") or "/" in text or "\\" in text or "\x00" in text
            or os.path.isabs(text)):
        raise ValueError(f"{what}={text[:80]!r}: must be a plain name (no '/', '\\', '..' or absolute path)")
    return text


def atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp_path)`` then rename the temporary file onto ``path`` (same directory, so the
    rename is atomic on POSIX). Orphaned temporary files of earlier, killed writes of ``path`` are removed
    first."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temp_files(path.parent, path.name)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{HOST}-{os.getpid()}.", suffix=".tmp" + path.suffix,
                               dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        write(tmp_path)
        os.chmod(tmp_path, FILE_MODE)
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()
    return path


def atomic_write_text(path: Path, text: str) -> Path:
    return atomic_write(path, lambda p: p.write_text(text))


def atomic_write_json(path: Path, obj) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(o):
    # numpy scalars and arrays, recognised without importing numpy (the CLI answers a bad key before any
    # heavy import, and it imports this module)
    if type(o).__module__ == "numpy" and hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def output_dir(path, key: str = "out", create: bool = True) -> Path:
    """``path`` as a writable output folder, created if needed (``create=False``: only checked, so a run that
    fails its other checks leaves nothing behind); a ValueError naming ``key`` when it is an existing file,
    cannot be created, or is not writable (never a traceback from deep inside a run)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{key}={path}: is an existing file, not a folder; give a folder for the outputs")
    if not create:
        parent = next((p for p in [path, *path.parents] if p.exists()), Path("."))
        if not parent.is_dir():
            raise ValueError(f"{key}={path}: cannot create the output folder ({parent} is a file)")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise ValueError(f"{key}={path}: the output folder is not writable ({parent})")
        return path
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"{key}={path}: cannot create the output folder ({exc.strerror or exc})") from exc
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"{key}={path}: the output folder is not writable")
    return path


# torch.save writes a zip archive (since torch 1.6); older files are a bare pickle (protocol 2+: byte 0x80)
TORCH_MAGIC = (b"PK\x03\x04", b"\x80")


def checkpoint_file_problem(path: Path, what: str = "checkpoint file",
                            safetensors_kind: str = "pairint safetensors model") -> str | None:
    """Why ``path`` cannot be a model file, from its first bytes alone (no torch import, so a wrong file is
    named in well under a second); None when it may be one. Its contents are checked when it is loaded.
    ``what`` / ``safetensors_kind``: what the file was meant to be, for the message."""
    path = Path(path)
    if not path.is_file():
        return "no such file" if not path.exists() else f"a folder, not a {what}"
    size = path.stat().st_size
    if size == 0:
        return "the file is empty"
    with open(path, "rb") as fh:
        head = fh.read(16)
    if path.suffix == ".safetensors":
        # 8 bytes little-endian: the JSON header's length, then the header itself
        header_len = int.from_bytes(head[:8], "little") if len(head) >= 8 else 0
        if not (head[8:9] == b"{" and 8 + header_len <= size):
            return f"not a {safetensors_kind} (no JSON header after its first 8 bytes)"
        return None
    if not head.startswith(TORCH_MAGIC):
        return (f"not a readable PyTorch checkpoint (it starts with {head!r}, not a zip archive or a pickle: "
                "another kind of file)")
    return None
