"""Where numba caches armbench's compiled kernels.

numba's on-disk cache checks only the source file of each function, not the
functions it calls in other files, so a changed law could run stale code from a
kernel compiled against its old version.  armbench therefore caches into a folder
named by a hash of its source files that hold kernels: any change to one of them
starts a fresh cache.  A user's ``NUMBA_CACHE_DIR`` is respected.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def configure() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    import numba

    root = Path(__file__).parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        data = p.read_bytes()
        if b"@njit" not in data:      # only files with compiled kernels matter
            continue
        h.update(str(p.relative_to(root)).encode())
        h.update(data)
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "armbench-numba"
    target = base / h.hexdigest()[:16]
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    numba.config.CACHE_DIR = str(target)
