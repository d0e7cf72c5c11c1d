"""numba cache location: a writable cache directory is always found."""

from __future__ import annotations

import tempfile
from pathlib import Path

from posedyn_cli.learning.diffeo_jit import choose_cache_dir, is_writable_dir


def test_choose_cache_dir(tmp_path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    unwritable = blocker / "cache"  # cannot be created under a regular file
    writable = tmp_path / "ok"
    assert not is_writable_dir(unwritable)
    assert is_writable_dir(writable)
    # numba finds a directory itself: in-tree, user-wide or NUMBA_CACHE_DIR
    assert choose_cache_dir(writable, unwritable, None) is None
    assert choose_cache_dir(unwritable, writable, None) is None
    assert choose_cache_dir(unwritable, unwritable, str(writable)) is None
    # none of them writable (read-only site-packages, no home): a per-user temp directory
    forced = choose_cache_dir(unwritable, unwritable, str(unwritable))
    assert forced is not None and forced.parent == Path(tempfile.gettempdir())
    assert forced.name.startswith("posedyn-numba-cache-")
