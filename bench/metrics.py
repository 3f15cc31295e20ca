"""Picture metrics: SSIM (whole and in the highlights), PSNR and FLIP, from scikit-image and flip-evaluator.

SSIM is reports.pictures.ssim_map, the one recipe (Wang et al. 2004, doi:10.1109/TIP.2003.819861: luminance,
Gaussian window sigma 1.5 (11x11), K1 0.01, K2 0.03, population covariance, data_range 1), which the pages' error
maps use too; here the pictures are checked first.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reports.pictures import LUMA
from reports import pictures

from .errors import BenchError
#: SSIM window half-width: skimage uses an 11x11 window for sigma 1.5 (truncate 3.5).
SSIM_RADIUS = 5
#: A pixel is in the highlights where the reference's specular-only luminance is at least this fraction of the
#: view's brightest specular luminance: the mask follows the model's own specular range (Ks 0.04 plastic and
#: Ks 1 chrome both have highlights).
HIGHLIGHT_FRACTION = 0.1
#: A view whose brightest specular luminance is below one 8-bit step has no highlights to judge.
HIGHLIGHT_FLOOR = 1.0 / 255.0


def _check_pair(a, b, what: str) -> tuple[np.ndarray, np.ndarray]:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise BenchError(f"{what}: pictures of different sizes {a.shape} and {b.shape}; render both at one size")
    if a.ndim != 3 or a.shape[2] != 3:
        raise BenchError(f"{what}: pictures must be (height, width, 3), got {a.shape}")
    if min(a.shape[:2]) < 2 * SSIM_RADIUS + 1:
        raise BenchError(f"{what}: pictures must be at least {2 * SSIM_RADIUS + 1} pixels a side, got {a.shape[:2]}")
    if not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise BenchError(f"{what}: pictures hold NaN or inf")
    return a, b


def luminance(image) -> np.ndarray:
    return np.asarray(image, dtype=np.float64) @ LUMA


def ssim_map(a, b) -> np.ndarray:
    """The SSIM map (h, w) of the luminance of two pictures (checked: same shape, finite, large enough)."""
    return pictures.ssim_map(*_check_pair(a, b, "ssim"))


@dataclass(frozen=True)
class Masked:
    """A value over a mask, or NaN with the reason when the mask is empty."""

    value: float
    pixels: int
    reason: str = ""


@dataclass(frozen=True, eq=False)
class Highlights:
    """The highlight mask of one view, how it was made, and why it is empty where it is.

    mask : (h, w) bool; peak : brightest specular-only luminance of the view; threshold : the luminance a
    pixel needs (HIGHLIGHT_FRACTION of the peak); reason : '' where the mask has pixels
    """

    mask: np.ndarray
    peak: float
    threshold: float
    reason: str = ""

    @property
    def pixels(self) -> int:
        return int(self.mask.sum())

    def info(self) -> dict:
        return {"peak": self.peak, "threshold": self.threshold, "pixels": self.pixels, "note": self.reason}


def ssim(a, b) -> float:
    return float(ssim_map(a, b).mean())


def masked_mean(values: np.ndarray, mask: np.ndarray, *,
                empty_reason: str = "empty highlight mask: no pixel has a strong specular term") -> Masked:
    mask = np.asarray(mask, dtype=bool)
    if values.shape != mask.shape:
        raise BenchError(f"mask of shape {mask.shape} does not fit a map of shape {values.shape}")
    n = int(mask.sum())
    if n == 0:
        return Masked(float("nan"), 0, empty_reason)
    return Masked(float(values[mask].mean()), n)


def no_highlights(shape: tuple[int, int], reason: str) -> Highlights:
    """An empty mask with its reason (a scene without a specular term, for example)."""
    return Highlights(np.zeros(shape, dtype=bool), float("nan"), float("nan"), reason)


def highlights(specular, *, fraction: float = HIGHLIGHT_FRACTION, floor: float = HIGHLIGHT_FLOOR,
               radius: int = SSIM_RADIUS) -> Highlights:
    """Where the specular-only picture (h, w, 3) is at least `fraction` of its brightest luminance, widened by
    the SSIM window so that the window around each highlight pixel counts. Empty, with the reason, where the
    brightest luminance is below `floor`."""
    from scipy.ndimage import binary_dilation
    lum = luminance(specular)
    peak = float(lum.max()) if lum.size else 0.0
    if not peak >= floor:
        return Highlights(np.zeros(lum.shape, dtype=bool), peak, float("nan"),
                          f"no highlight in this view: the brightest specular luminance {peak:.4f} is below the "
                          f"floor {floor:.4f} (one 8-bit step)")
    threshold = fraction * peak
    strong = lum >= threshold
    if radius > 0:
        strong = binary_dilation(strong, structure=np.ones((2 * radius + 1, 2 * radius + 1), dtype=bool))
    return Highlights(strong, peak, threshold)


def psnr(reference, test) -> float:
    """PSNR in dB with data_range 1; inf for identical pictures. skimage's peak_signal_noise_ratio on float64
    pictures, bit for bit (the same mean and log), without the scipy.stats it imports (sign_test_rank's reason)."""
    a, b = _check_pair(reference, test, "psnr")
    if np.array_equal(a, b):
        return float("inf")
    return float(10 * np.log10(1.0 / np.mean((a - b) ** 2, dtype=np.float64)))


def flip(reference, test) -> float:
    """Mean LDR-FLIP error (0 = identical). Inputs are checked here first: flip-evaluator exits the process
    on bad input instead of raising."""
    return _flip32(*_flip_inputs(reference, test))


def flip_each(reference, tests) -> list[float]:
    """flip(reference, t) for each t. flip-evaluator runs on one core and holds the GIL; with two or more
    pictures the first goes to a helper process (bench.helper) while this one does the rest, which halves the
    wall time on two cores (it runs between timed cases, never beside a timed frame)."""
    inputs = [_flip_inputs(reference, t) for t in tests]
    if len(inputs) < 2:
        return [_flip32(*i) for i in inputs]
    pending = _flip_helper().submit(_flip32, *inputs[0])
    rest = [_flip32(*i) for i in inputs[1:]]
    return [pending.result()] + rest


def _flip_inputs(reference, test) -> tuple[np.ndarray, np.ndarray]:
    a, b = _check_pair(reference, test, "flip")
    if a.min() < 0 or a.max() > 1 or b.min() < 0 or b.max() > 1:
        raise BenchError("flip: LDR pictures must be in [0, 1]")
    return np.ascontiguousarray(a, dtype=np.float32), np.ascontiguousarray(b, dtype=np.float32)


def _flip32(a32: np.ndarray, b32: np.ndarray) -> float:
    import flip_evaluator
    _, mean_error, _ = flip_evaluator.evaluate(a32, b32, "LDR", inputsRGB=True, applyMagma=False,
                                               computeMeanError=True)
    return float(mean_error)


_HELPER = None


def _flip_helper():
    """One helper process for the life of this one, ended at exit."""
    global _HELPER
    if _HELPER is None:
        import atexit

        from .helper import Helper
        _HELPER = Helper()
        atexit.register(_HELPER.close)
    return _HELPER


def downsample(image, factor: int) -> np.ndarray:
    """Box-filter a supersampled picture (h*f, w*f, c), any dtype, to (h, w, c) float64 (in the input's units:
    uint8 in, 0..255 out), without a float64 copy of the large picture."""
    a = np.asarray(image)
    h, w = a.shape[0] // factor, a.shape[1] // factor
    return a[:h * factor, :w * factor].reshape(h, factor, w, factor, -1).mean(axis=(1, 3), dtype=np.float64)


def difference_heatmap(a, b, *, scale: float = 8.0) -> np.ndarray:
    """|a - b| in luminance, amplified by `scale`, as a black-red-yellow-white RGB picture in [0, 1]."""
    d = np.clip(np.abs(luminance(a) - luminance(b)) * scale, 0, 1) * 3
    return np.stack([np.clip(d, 0, 1), np.clip(d - 1, 0, 1), np.clip(d - 2, 0, 1)], axis=-1)
