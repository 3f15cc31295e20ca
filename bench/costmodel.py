"""The cost model: frame time fitted as t = a + b*triangles + c*pixels, per mode, with standard errors."""
from __future__ import annotations

import numpy as np

from bench.results.document import CostModel, Fit


def fit(frame_ms, triangles, pixels) -> dict:
    """Least squares fit of frame_ms = a + b*(triangles/1e6) + c*(pixels/1e6).

    Returns a_ms, ms_per_mtri, ms_per_mpix and their standard errors (*_se), r2 and n. With one picture size
    the pixel term cannot be told from the constant: ms_per_mpix is NaN and `note` says so.
    """
    t = np.asarray(frame_ms, dtype=np.float64)
    tri = np.asarray(triangles, dtype=np.float64) / 1e6
    pix = np.asarray(pixels, dtype=np.float64) / 1e6
    columns, names = [np.ones_like(t), tri], ["a_ms", "ms_per_mtri"]
    note = ""
    if np.unique(pix).size > 1:
        columns.append(pix)
        names.append("ms_per_mpix")
    else:
        note = "one picture size: the per-pixel cost is not separable from the constant"
    x = np.column_stack(columns)
    out = {name: float("nan") for name in ("a_ms", "ms_per_mtri", "ms_per_mpix")}
    out.update({f"{name}_se": float("nan") for name in ("a_ms", "ms_per_mtri", "ms_per_mpix")})
    out.update(n=int(t.size), r2=float("nan"), note=note)
    if t.size <= x.shape[1] or np.linalg.matrix_rank(x) < x.shape[1]:
        out["note"] = (note + "; " if note else "") + f"too few distinct cases ({t.size}) to fit"
        return out
    coef, *_ = np.linalg.lstsq(x, t, rcond=None)
    residual = t - x @ coef
    dof = t.size - x.shape[1]
    sigma2 = float(residual @ residual) / dof
    cov = sigma2 * np.linalg.inv(x.T @ x)
    for i, name in enumerate(names):
        out[name], out[f"{name}_se"] = float(coef[i]), float(np.sqrt(cov[i, i]))
    total = float(((t - t.mean()) ** 2).sum())
    out["r2"] = 1.0 - float(residual @ residual) / total if total > 0 else float("nan")
    return out


def fit_rows(rows, modes=("vertex", "fragment")) -> CostModel:
    """The cost model of typed case rows (results.json's `cost_model`): a fit(...) per mode and sampling, over
    the rows of each; samplings in the rows' order."""
    samplings = list(dict.fromkeys(r.sampling for r in rows))
    fits = []
    for mode in modes:
        for s in samplings:
            sel = [r for r in rows if r.mode == mode and r.sampling == s]
            found = fit([r.timing.frame_ms for r in sel], [r.level.triangles for r in sel],
                        [r.width * r.height for r in sel])
            fits.append(Fit(mode=mode, sampling=s, **found))
    return CostModel(tuple(fits))
