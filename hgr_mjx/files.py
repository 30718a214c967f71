"""Atomic file writes: a temporary file in the same directory, then a rename."""

from __future__ import annotations

import json
import os
import tempfile


def write_json(path: str, obj) -> None:
    """Write `obj` as JSON at `path` so that readers see the old file or the new one, never a part."""
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), prefix='.' + os.path.basename(path),
                               suffix='.tmp')
    try:
        with os.fdopen(fd, 'w') as f:
            json.dump(obj, f, indent=2)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
