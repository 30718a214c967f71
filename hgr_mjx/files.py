"""Atomic file writes: a temporary file in the same directory, then a rename."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile


@contextlib.contextmanager
def atomic_output(path: str, suffix: str = '.tmp'):
    """Yield a temporary path beside `path`; on success it replaces `path`, on error it is removed.

    Readers see the old file or the new one, never a part of it.
    """
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix='.' + os.path.basename(path) + '.', suffix=suffix)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_json(path: str, obj) -> None:
    """Write `obj` as JSON at `path`, atomically."""
    with atomic_output(path) as tmp, open(tmp, 'w') as f:
        json.dump(obj, f, indent=2)
