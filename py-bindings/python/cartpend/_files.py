"""Writing output files without destroying inputs (issue 34: `cartpend export m.zip --out m.zip`
replaced the model).

Every writer of the package checks its output against its inputs first (`refuse_inputs`), then
writes a file beside the target and renames it over it (`write_atomically`): a failed or
interrupted write leaves the earlier file as it was, and a reader never sees half a file.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def same_file(a: str | Path, b: str | Path) -> bool:
    """True when `a` and `b` name one file (the same inode, through links too, or the same
    resolved path when either does not exist yet)."""
    a, b = Path(a), Path(b)
    try:
        return os.path.samefile(a, b)
    except OSError:
        return a.resolve() == b.resolve()


def refuse_inputs(out: str | Path, inputs: dict[str, str | Path | None], option: str = "--out") -> None:
    """A clear error when the output `out` is one of the `inputs` (what each one is -> its path)."""
    for what, path in inputs.items():
        if path is not None and same_file(out, path):
            raise ValueError(f"{option}: {out} is {what}, an input of this command: it would be overwritten; "
                             f"choose another output file")


def write_atomically(path: str | Path, data: str | bytes) -> Path:
    """`data` into `path` through a temporary file in its directory, flushed and renamed over it.
    The new file gets the mode a plain `open` would give it (0666 less the umask)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
            fh.flush()
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
