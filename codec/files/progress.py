"""Progress bars on stderr for long encodes and decodes (only when stderr is a terminal)."""

from __future__ import annotations

import sys

from tqdm import tqdm


def progress_bar(total: int | None, desc: str, quiet: bool = False) -> tqdm:
    """A frame counter on stderr; silent when ``quiet``, when stderr is not a terminal, or closed."""
    silent = True if quiet or sys.stderr is None else None  # None: tqdm shows it on a terminal only
    return tqdm(total=total, desc=desc, unit="frame", file=sys.stderr, disable=silent, leave=False)
