"""Pictures to files: the one PNG writer of the harness (encoded by reports.html.encode_png)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.results.files import write_atomic
from reports.html import encode_png


def save_png(path: Path, image: np.ndarray) -> None:
    """Write (h, w, 3) float in [0, 1] as an 8-bit PNG, atomically."""
    write_atomic(Path(path), encode_png(image))
