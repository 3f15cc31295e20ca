"""Pictures for the pages: renders/ PNGs read with bounds, crops enlarged nearest-neighbour with a mask outlined,
and per-pixel error maps (1 - SSIM against the reference, as bench.metrics measures it) as heat maps with their
colour bar. Everything a page embeds is a data URI (PNG) or inline SVG text."""
from __future__ import annotations

import base64
import io
import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bench.results.schema import ResultsError, byte_limit, read_bytes, render_name

#: Bytes read from one picture of renders/ (a PNG the run wrote: 1280x720 takes about 1 MB); the environment
#: variable raises it. A larger file, one that is not a regular file, or not a PNG, is left out with a warning.
MAX_PICTURE_BYTES = 256 << 20
PICTURE_BYTES_VARIABLE = "SHADEBENCH_MAX_PICTURE_BYTES"
#: Pixels of one picture decoded: the largest framebuffer GL draws (meshes.limits.MAX_FRAMEBUFFER_SIDE squared;
#: reports imports no other package, so the value is written here too and tests/test_architecture holds the two
#: equal).
MAX_PICTURE_PIXELS = 16384 * 16384
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: Rec. 709 luminance weights: SSIM is measured on this luminance (ssim_map, the one SSIM recipe; bench.metrics
#: measures the results' SSIM with it).
LUMA = np.array([0.2126, 0.7152, 0.0722])
#: The smallest width (px) of a crop as the file holds it: enlarged by a whole factor to at least this.
CROP_WIDTH = 256
#: The colour of a mask's outline on a picture, and on an error map.
OUTLINE = (1.0, 0.85, 0.0)
MAP_OUTLINE = (0.3, 0.85, 1.0)
ERROR_MAP = "inferno"


def data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode()


def folded(error: BaseException) -> str:
    """An error's message on one line."""
    return " ".join(str(error).split())


def png_bytes(path: Path) -> bytes | None:
    """A picture's PNG bytes, None where there is none (an interrupted run's, say), or None with a warning where
    the file is not a regular file, larger than the limit or not a PNG."""
    if not path.exists():
        return None
    try:
        data = read_bytes(path, "picture", byte_limit(PICTURE_BYTES_VARIABLE, MAX_PICTURE_BYTES),
                          PICTURE_BYTES_VARIABLE)
    except (ResultsError, OSError) as e:
        warnings.warn(f"{folded(e)}; the report leaves this picture out", stacklevel=3)
        return None
    if not data.startswith(PNG_SIGNATURE):
        warnings.warn(f"{path}: not a PNG file; the report leaves this picture out", stacklevel=3)
        return None
    return data


def picture(path: Path) -> np.ndarray | None:
    """A picture of renders/ as (h, w, 3) float in [0, 1], or None (see png_bytes; a PNG that does not decode,
    or of more than MAX_PICTURE_PIXELS, is left out with a warning)."""
    from PIL import Image
    data = png_bytes(path)
    if data is None:
        return None
    try:
        with Image.open(io.BytesIO(data)) as image:
            if image.width * image.height > MAX_PICTURE_PIXELS:
                raise ValueError(f"{image.width}x{image.height} pixels, more than {MAX_PICTURE_PIXELS}")
            return np.asarray(image.convert("RGB"), dtype=np.float64) / 255
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as e:
        warnings.warn(f"{path}: not a picture the report can read ({folded(e)}); the report leaves it out",
                      stacklevel=3)
        return None


def mask(path: Path) -> np.ndarray | None:
    """A mask PNG of renders/ (white where set) as (h, w) bool, or None where the file is absent (picture)."""
    p = picture(path)
    return None if p is None else p[..., 0] > 0.5


def file_uri(path: Path) -> str | None:
    data = png_bytes(path)
    return None if data is None else data_uri(data)


def encode_png(image: np.ndarray) -> bytes:
    """(h, w, 3) float in [0, 1] as 8-bit PNG bytes (rounded to the nearest step): the one PNG encoder, for the
    report's inline pictures and the harness's files (bench.images)."""
    from PIL import Image
    buffer = io.BytesIO()
    Image.fromarray((np.clip(image, 0, 1) * 255).round().astype(np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


def ssim_map(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The SSIM map (h, w) of two pictures (h, w, 3) float in [0, 1]: the one recipe of every SSIM shadebench
    reports, Wang et al. 2004 (doi:10.1109/TIP.2003.819861) on the luminance (LUMA), Gaussian window sigma 1.5
    (11x11), K1 0.01, K2 0.03, population covariance, data range 1 (scikit-image)."""
    from skimage.metrics import structural_similarity
    _, full = structural_similarity(np.asarray(a, dtype=np.float64) @ LUMA, np.asarray(b, dtype=np.float64) @ LUMA,
                                    data_range=1.0, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                                    full=True)
    return full


def error_map(picture_: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """1 - SSIM per pixel of a picture against the reference (ssim_map: the SSIM of the results, here on the
    reference's 8-bit PNG), (h, w) in [0, 2]."""
    return 1.0 - ssim_map(picture_, reference)


def densest_window(weight: np.ndarray, box: int) -> tuple[int, int] | None:
    """Centre (row, col) of the box x box window with the largest sum of `weight` (h, w); None where it is all
    zero."""
    if not np.any(weight > 0):
        return None
    s = np.pad(weight.astype(np.float64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    h, w = weight.shape
    b = min(box, h, w)
    window = s[b:, b:] - s[:-b, b:] - s[b:, :-b] + s[:-b, :-b]
    r, c = np.unravel_index(np.argmax(window), window.shape)
    return int(r + b // 2), int(c + b // 2)


def densest_spot(weight: np.ndarray, box: int) -> tuple[int, int] | None:
    """Where `weight` (h, w) is most concentrated at half the box's scale (its mean over a box/2 square is
    largest): a window centred there holds one blob whole rather than the edges of two. None where it is all
    zero."""
    from scipy.ndimage import uniform_filter
    if not np.any(weight > 0):
        return None
    smooth = uniform_filter(weight.astype(np.float64), size=max(3, box // 2), mode="constant")
    r, c = np.unravel_index(np.argmax(smooth), smooth.shape)
    return int(r), int(c)


@dataclass(frozen=True)
class Window:
    """A square crop: its top-left corner, side (px of the picture) and whole enlargement factor."""

    row: int
    col: int
    side: int
    zoom: int

    @classmethod
    def around(cls, center, side: int, shape, width: int = CROP_WIDTH) -> "Window":
        h, w = shape[:2]
        b = int(max(1, min(side, h, w)))
        r0 = int(np.clip(center[0] - b // 2, 0, h - b))
        c0 = int(np.clip(center[1] - b // 2, 0, w - b))
        return cls(r0, c0, b, max(1, math.ceil(width / b)))

    def cut(self, image: np.ndarray) -> np.ndarray:
        """The window of `image`, enlarged nearest-neighbour."""
        crop = image[self.row:self.row + self.side, self.col:self.col + self.side]
        return np.repeat(np.repeat(crop, self.zoom, 0), self.zoom, 1)

    def outlined(self, image: np.ndarray, outline: np.ndarray | None, color=OUTLINE) -> np.ndarray:
        """The enlarged window with the edge of `outline` ((h, w) bool, the picture's size) drawn one or two
        screen pixels wide, where the outline has the picture's size."""
        out = self.cut(image)
        if outline is not None and outline.shape == image.shape[:2]:
            from scipy.ndimage import binary_erosion
            big = self.cut(outline)
            width = 2 if self.zoom >= 3 else 1
            out = out.copy()
            out[big & ~binary_erosion(big, iterations=width, border_value=1)] = color
        return out


def heat(values: np.ndarray, vmax: float) -> np.ndarray:
    """(h, w) values from 0 to vmax as an RGB heat map (matplotlib's ERROR_MAP), (h, w, 3) in [0, 1]."""
    import matplotlib
    cmap = matplotlib.colormaps[ERROR_MAP]
    return cmap(np.clip(values / vmax, 0, 1))[..., :3]


def map_scale(maps) -> float:
    """One colour scale for error maps shown side by side: the 99.5th percentile of their values, at least
    0.01 (so identical pictures show black, not noise stretched to full scale)."""
    values = np.concatenate([np.ravel(m) for m in maps]) if maps else np.zeros(1)
    return float(max(0.01, np.quantile(values, 0.995)))


def colour_bar(vmax: float, label: str = "1 \u2212 SSIM against the reference") -> str:
    """A vertical colour bar of the error maps' scale, as inline SVG text."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    from .plots import svg_text
    fig, ax = plt.subplots(figsize=(1.25, 3.0), dpi=100)
    bar = fig.colorbar(ScalarMappable(Normalize(0, vmax), ERROR_MAP), cax=ax)
    bar.set_label(label, fontsize=8)
    bar.ax.tick_params(labelsize=7)
    return svg_text(fig)


@dataclass(frozen=True)
class Shot:
    """The pictures of one case under renders/: its view, size, level and sampling."""

    view: int
    width: int
    height: int
    lod: str
    sampling: str

    def path(self, renders: Path, kind: str) -> Path:
        """renders/ file of `kind`: 'vertex' or 'fragment' (this level and sampling), 'reference', 'highlights'."""
        where = {"lod": self.lod, "sampling": self.sampling} if kind in ("vertex", "fragment", "diff") else {}
        return renders / render_name(kind, view=self.view, size=(self.width, self.height), **where)


def trio(renders: Path, shot: Shot, window_side: int, *, center=None,
         region_mask: np.ndarray | None = None) -> dict | None:
    """Reference, per-vertex and per-fragment of one case (`shot`), cropped to one window and enlarged, the
    highlight mask (or `region_mask`) outlined; below them each mode's 1 - SSIM map against the reference, on one
    scale, with the colour bar. The window is centred on `center`, else where per-vertex's error most exceeds
    per-fragment's inside the outline. None where a picture is missing."""
    ref = picture(shot.path(renders, "reference"))
    modes = {m: picture(shot.path(renders, m)) for m in ("vertex", "fragment")}
    if ref is None or any(p is None or p.shape != ref.shape for p in modes.values()):
        return None
    outline = region_mask if region_mask is not None else mask(shot.path(renders, "highlights"))
    if outline is not None and outline.shape != ref.shape[:2]:
        outline = None
    maps = {m: error_map(p, ref) for m, p in modes.items()}
    if center is None:
        worse = np.clip(maps["vertex"] - maps["fragment"], 0, None)
        weight = worse * (outline if outline is not None and outline.any() else 1.0)
        center = densest_spot(weight, window_side) or (ref.shape[0] // 2, ref.shape[1] // 2)
    win = Window.around(center, window_side, ref.shape)
    vmax = map_scale([win.cut(m) for m in maps.values()])
    out = {"reference": data_uri(encode_png(win.outlined(ref, outline))),
           **{m: data_uri(encode_png(win.outlined(p, outline))) for m, p in modes.items()},
           **{f"{m}_map": data_uri(encode_png(win.outlined(heat(e, vmax), outline, MAP_OUTLINE)))
              for m, e in maps.items()},
           "colour_bar": colour_bar(vmax), "vmax": vmax, "view": shot.view, "lod": shot.lod, "sampling": shot.sampling,
           "window": win, "crop_px": win.side * win.zoom}
    inside = outline if outline is not None and outline.any() else np.ones(ref.shape[:2], dtype=bool)
    out.update({f"{m}_error": float(np.mean(e[inside])) for m, e in maps.items()})
    return out
