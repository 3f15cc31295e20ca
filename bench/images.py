"""Pictures to files: the one PNG writer of the harness."""
from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from reports.files import write_atomic


def save_png(path: Path, image: np.ndarray) -> None:
    """Write (h, w, 3) float in [0, 1] as an 8-bit PNG, atomically."""
    from PIL import Image
    buffer = io.BytesIO()
    Image.fromarray((np.clip(image, 0, 1) * 255).round().astype(np.uint8)).save(buffer, format="PNG")
    write_atomic(Path(path), buffer.getvalue())
