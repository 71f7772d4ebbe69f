"""Robust plane fitting: MLESAC (Torr and Zisserman 2000), MSAC and plain RANSAC.

All three draw minimal 3-point samples and differ only in how a hypothesis is scored on the
residuals ``e`` (signed point-to-plane distances):

- ``"ransac"``: number of points with ``|e| < T`` (higher is better);
- ``"msac"``: ``sum(min(e**2, T**2))`` (lower is better), what MATLAB's ``pcfitplane`` does;
- ``"mlesac"``: negative log-likelihood of a mixture of Gaussian inliers (``sigma``) and
  uniform outliers over a window ``nu``, with the mixing weight ``gamma`` found by a few EM
  steps per hypothesis (lower is better).

``T = threshold_sigmas * sigma``. When ``sigma_m`` is not given it is estimated robustly first
(least quantile of squares, the 30 % quantile, over the first batch of hypotheses), so the same
code serves a 0.5 mm and a 5 mm sensor. Sampling stops adaptively: once the best hypothesis's
inlier share ``eps`` makes ``1 - (1 - eps^3)^k`` reach ``confidence``. The best hypothesis is
refined by total least squares on its inliers, twice (a random subset, then all points, or an
evenly strided subset of ``refine_points`` of them), re-estimating ``sigma`` from the inliers'
median residual each time; the final inlier flags are computed for every point.

The points are held as three coordinate rows, (3, n): with a few thousand points every step is
a handful of numpy calls, and row-wise products and gathers are several times faster than on
(n, 3) rows. A caller that has its points that way passes ``array.T`` and nothing is copied.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scipy.linalg import lapack

from .errors import PerceptionError

__all__ = ["METHODS", "PlaneFit", "fit_plane", "plane_residuals", "fit_plane_lstsq"]

METHODS = ("mlesac", "msac", "ransac")
_BATCH = 16
_FIRST_BATCH = 64
_EM_STEPS = 5
_REFINE_SUBSET = 1024
# (quantile of e^2, the matching |z| quantile of a unit normal): sigma = sqrt(Q) / z
_LQS_LEVELS = ((0.3, 0.38532), (0.5, 0.67449), (0.7, 1.03643))
_MAD_TO_SIGMA = 1.4826


@dataclass(frozen=True)
class PlaneFit:
    """A plane ``normal . x = offset_m`` and how well it explains the points.

    Attributes
    ----------
    normal : (3,) float
        Unit normal, same frame as the points; oriented along ``normal_hint`` when one was given.
    offset_m : float
    inlier_mask : (n,) bool
        ``|residual| < threshold_m`` for the final plane.
    sigma_m : float
        Inlier noise scale used for the final classification.
    threshold_m : float
    residual_rms_m : float
        RMS distance of the inliers to the plane.
    inlier_ratio : float
        Share of the input points that are inliers.
    mixing : float
        MLESAC's EM mixing weight gamma of the best minimal-sample hypothesis, on the scoring
        subset (its inlier share for the other methods).
    n_hypotheses : int
        Minimal samples scored (degenerate or constraint-violating samples excluded).
    method : str
    """

    normal: np.ndarray
    offset_m: float
    inlier_mask: np.ndarray
    sigma_m: float
    threshold_m: float
    residual_rms_m: float
    inlier_ratio: float
    mixing: float
    n_hypotheses: int
    method: str

    @property
    def n_inliers(self) -> int:
        return int(np.count_nonzero(self.inlier_mask))


def plane_residuals(points_m, normal, offset_m) -> np.ndarray:
    """Signed distances (n,) of (n, 3) points to the plane ``normal . x = offset_m``."""
    return np.asarray(points_m, dtype=float) @ np.asarray(normal, dtype=float) - offset_m


def _weighted_plane(q, w):
    """Total least-squares plane of (3, m) points ``q`` with weights ``w`` (m,) >= 0 (a 0/1
    float mask selects inliers without a gather): ``(normal, offset)``."""
    total = w.sum()
    if not total > 0:
        raise PerceptionError("no point has positive weight")
    c = (q @ w) / total
    # raw second moments less the mean's: without a centred copy of q, and exact enough for
    # points already centred near their mean
    scatter = (q * w) @ q.T
    scatter -= total * np.outer(c, c)
    # LAPACK's symmetric eigensolver directly: np.linalg.eigh's wrapper costs more than a 3x3
    evals, evecs, info = lapack.dsyev(scatter)
    if info != 0 or evals[1] <= 1e-12 * max(evals[2], 1e-300):
        raise PerceptionError("points are collinear or coincident: the plane is undetermined")
    n = evecs[:, 0]
    return n, float(n @ c)


def fit_plane_lstsq(points_m, weights=None):
    """Total least-squares plane through (n >= 3, 3) points: returns ``(normal, offset_m)``.

    ``weights`` (n,) >= 0 weight the points (a 0/1 mask selects inliers without copying).
    """
    p = np.asarray(points_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 3:
        raise PerceptionError(f"need at least 3 points of shape (n, 3), got {p.shape}")
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=float)
    mean = p.sum(axis=0) / len(p)
    n, offset = _weighted_plane(np.ascontiguousarray((p - mean).T), w)
    return n, offset + float(n @ mean)


def _hypotheses(q, rng, count, hint, cos_max):
    """Minimal-sample planes through (3, n) points ``q``: unit normals (b, 3), offsets (b,)."""
    idx = rng.integers(0, q.shape[1], size=(count, 3))
    s = q.take(idx, axis=1)  # (3, count, 3): coordinate, sample, point
    a = s[:, :, 0]
    u, v = s[:, :, 1] - a, s[:, :, 2] - a  # (3, count)
    n = u[[1, 2, 0]] * v[[2, 0, 1]] - u[[2, 0, 1]] * v[[1, 2, 0]]
    norm2 = (n * n).sum(axis=0)
    scale2 = (u * u).sum(axis=0) * (v * v).sum(axis=0)
    ok = norm2 > 1e-12 * np.maximum(scale2, 1e-300)  # near-collinear samples: normal is noise
    n = (n[:, ok] / np.sqrt(norm2[ok])).T
    a = a[:, ok]
    if hint is not None:
        keep = np.abs(n @ hint) >= cos_max
        n, a = n[keep], a[:, keep]
    return n, (n * a.T).sum(axis=1)


def _mlesac_nll(e2, sigma, nu):
    """EM for the mixing weight and the negative log-likelihood, per hypothesis (columns of e2,
    (points, hypotheses)).

    With ``rho`` the ratio of the inlier to the outlier density, each point's inlier
    responsibility is ``gamma rho / (gamma rho + 1 - gamma)`` and its likelihood
    ``(gamma rho + 1 - gamma) / nu``. In float32: numpy vectorises exp and log only there, and
    the scores only rank hypotheses (the plane is refined by least squares afterwards).
    """
    rho = np.exp((e2 * (-0.5 / sigma**2)).astype(np.float32))
    rho *= np.float32(nu / (np.sqrt(2 * np.pi) * sigma))
    m = e2.shape[0]
    mean = np.full(m, 1.0 / m, dtype=np.float32)  # a vector-matrix product beats .mean
    gamma = np.full(e2.shape[1], 0.5, dtype=np.float32)
    z = np.empty_like(rho)
    for _ in range(_EM_STEPS):
        np.multiply(rho, gamma, out=z)
        z /= z + (1.0 - gamma)
        gamma = mean @ z
    np.multiply(rho, gamma, out=z)
    z += 1.0 - gamma
    nll = m * (np.log(nu) - (mean @ np.log(z)).astype(float))
    return nll, gamma.astype(float)


def _score(method, e2, sigma, threshold, nu):
    """Lower-is-better cost per hypothesis (columns of e2) and its estimated inlier share."""
    t2 = threshold**2
    if method == "ransac":
        inl = (e2 < t2).mean(axis=0)
        return -inl, inl
    if method == "msac":
        return np.minimum(e2, t2).sum(axis=0), (e2 < t2).mean(axis=0)
    return _mlesac_nll(e2, sigma, nu)


def _robust_sigma(e, n_params=3):
    e2 = np.asarray(e) ** 2
    n = max(len(e2), n_params + 1)
    half = len(e2) // 2
    med = float(np.partition(e2, half)[half]) if len(e2) else 0.0
    return _MAD_TO_SIGMA * (1.0 + 5.0 / (n - n_params)) * np.sqrt(med)


def fit_plane(points_m, method: str = "mlesac", *, sigma_m: float | None = None,
              threshold_sigmas: float = 2.5, normal_hint=None,
              max_normal_angle_deg: float | None = None, max_hypotheses: int = 512,
              confidence: float = 0.999, score_subset: int = 256,
              outlier_range_m: float | None = None, min_sigma_m: float = 1e-5,
              min_points: int = 10, refine_points: int = 8192, rng=0) -> PlaneFit:
    """Fit a plane to points with outliers.

    Parameters
    ----------
    points_m : (n, 3) float
        Points in any frame (metres). The transpose of a C-contiguous (3, n) array is used
        without a copy.
    method : {"mlesac", "msac", "ransac"}
    sigma_m : float, optional
        Inlier noise scale along the normal; estimated by least median of squares if None.
    threshold_sigmas : float
        Inlier threshold ``T`` in units of sigma.
    normal_hint : (3,) float, optional
        Expected normal direction (same frame). The result's normal is oriented along it.
    max_normal_angle_deg : float, optional
        With ``normal_hint``: hypotheses whose normal is further than this from
        ``+-normal_hint`` are rejected (the paper constrained ``pcfitplane`` to 0.5 deg of +z).
    max_hypotheses : int
        Upper bound on minimal samples; sampling stops earlier once ``confidence`` is reached
        for the best inlier share found.
    score_subset : int
        Hypotheses are scored on at most this many randomly chosen points.
    refine_points : int
        Minimal samples are drawn from, and the least-squares refinement uses, at most about
        this many points, evenly strided through the input (its order: for pixels, row-major,
        so the subset covers the whole surface); the final inlier classification uses all.
    outlier_range_m : float, optional
        MLESAC's uniform-outlier window ``nu``; default the extent of the points along the
        hint (without a hint: the residual range of the first good hypothesis), at least
        ``10 sigma``.
    rng : numpy.random.Generator or int
        Seed or generator; the same seed gives the same fit.

    Returns
    -------
    PlaneFit

    Raises
    ------
    ValueError
        Bad parameter values (names the parameter and the allowed range).
    PerceptionError
        Too few points, all samples degenerate, or no hypothesis satisfying the normal
        constraint.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if not (threshold_sigmas > 0 and np.isfinite(threshold_sigmas)):
        raise ValueError(f"threshold_sigmas must be > 0, got {threshold_sigmas}")
    if sigma_m is not None and not (np.isfinite(sigma_m) and sigma_m > 0):
        raise ValueError(f"sigma_m must be > 0 (or None to estimate), got {sigma_m}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if int(max_hypotheses) < 1:
        raise ValueError(f"max_hypotheses must be >= 1, got {max_hypotheses}")
    if int(score_subset) < 3:
        raise ValueError(f"score_subset must be >= 3, got {score_subset}")
    if int(min_points) < 3:
        raise ValueError(f"min_points must be >= 3, got {min_points}")
    if int(refine_points) < 3:
        raise ValueError(f"refine_points must be >= 3, got {refine_points}")
    p = np.asarray(points_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points_m must have shape (n, 3), got {p.shape}")
    pT = p.T
    n_pts = pT.shape[1]
    total = pT.sum(axis=1)  # NaN or inf in a sum means one in the points (metres do not overflow)
    if not np.isfinite(total).all():
        raise ValueError("points_m must be finite (drop invalid depth readings first)")
    if n_pts < min_points:
        raise PerceptionError(f"too few points for a plane fit: {n_pts} < min_points={min_points}")
    hint, cos_max = None, -1.0
    if normal_hint is not None:
        hint = np.asarray(normal_hint, dtype=float)
        if hint.shape != (3,) or not np.linalg.norm(hint) > 0:
            raise ValueError(f"normal_hint must be a non-zero (3,) vector, got {normal_hint}")
        hint = hint / np.linalg.norm(hint)
        if max_normal_angle_deg is not None:
            if not 0.0 < max_normal_angle_deg <= 90.0:
                raise ValueError(
                    f"max_normal_angle_deg must be in (0, 90], got {max_normal_angle_deg}")
            cos_max = np.cos(np.deg2rad(max_normal_angle_deg))
    rng = np.random.default_rng(rng)

    centre = total / n_pts
    # Sampling, scoring and refinement see an evenly strided subset of at most refine_points
    # (centred for conditioning, (3, m)); only the final classification sees every point, so
    # the cost beyond it is one pass per point.
    step = -(-n_pts // int(refine_points))
    q = np.subtract(pT[:, ::step], centre[:, None], order="C")
    n_q = q.shape[1]
    sub = q if n_q <= score_subset else q.take(rng.integers(0, n_q, size=score_subset), axis=1)

    best_cost, best, best_share = np.inf, None, 0.0
    n_scored, drawn, n_needed = 0, 0, max_hypotheses
    sigma = sigma_m
    nu = outlier_range_m
    # Until sigma is known, valid hypotheses accumulate until there are enough to bootstrap
    # it; the normal constraint turns down one to three samples in four (a thin triangle of
    # noisy points tilts), so the first draw is larger.
    batch = _BATCH if sigma is not None else _FIRST_BATCH
    pending = []
    while drawn < n_needed:
        count = min(batch, max_hypotheses - drawn)
        batch = _BATCH
        drawn += count
        normals, offsets = _hypotheses(q, rng, count, hint, cos_max)
        if sigma is None:
            pending.append((normals, offsets))
            if sum(len(x[0]) for x in pending) < _BATCH and drawn < max_hypotheses:
                continue
            if len(pending) > 1:
                normals = np.concatenate([x[0] for x in pending])
                offsets = np.concatenate([x[1] for x in pending])
        if len(normals) == 0:
            continue
        # (points, hypotheses): a hypothesis's weight then broadcasts along whole rows
        e = sub.T @ normals.T
        e -= offsets
        e2 = e * e
        if sigma is None or nu is None:
            # Least quantile of squares over the first hypotheses bootstraps the noise scale;
            # the 30 % quantile (not the median) keeps it right down to ~35 % inliers.
            ks = [int(level * (e2.shape[0] - 1)) for level, _ in _LQS_LEVELS]
            part = np.sort(e2.T, axis=1)  # one sort beats a multi-kth partition here
            k = int(np.argmin(part[:, ks[0]]))
            if sigma is None:
                sigma = min_sigma_m
                for kk, (_, z) in zip(ks, _LQS_LEVELS):
                    # Quantised depth puts many residuals at exactly the same value (zero for
                    # a plane through one depth step): go up to a quantile that sees the noise.
                    if part[k, kk] > (min_sigma_m * z) ** 2:
                        sigma = float(np.sqrt(part[k, kk])) / z
                        break
            if nu is None:
                span = hint @ sub if hint is not None else e[:, k]
                nu = float(span.max() - span.min())
            nu = max(nu, 10.0 * sigma)
        cost, share = _score(method, e2, sigma, threshold_sigmas * sigma, nu)
        n_scored += len(normals)
        k = int(np.argmin(cost))
        if cost[k] < best_cost:
            best_cost, best, best_share = cost[k], (normals[k], offsets[k]), float(share[k])
            eps = min(max(best_share, 1e-6), 1.0)
            if eps >= 1.0:
                n_needed = drawn
            else:
                need = np.log(1.0 - confidence) / np.log1p(-eps**3)
                n_needed = int(min(max_hypotheses, max(_BATCH, np.ceil(need))))
    if best is None:
        why = ("no sample satisfied the normal constraint" if hint is not None
               and cos_max > -1.0 else "every sample was degenerate (collinear points)")
        raise PerceptionError(f"plane fit failed: {why}")

    # Least-squares refinement: once on a random subset (cheap, moves the plane most), then
    # on all points; sigma is re-estimated from the inlier residuals each time.
    normal, offset = best
    threshold = threshold_sigmas * sigma
    subset = n_q > 2 * _REFINE_SUBSET
    refine_sets = [q.take(rng.integers(0, n_q, size=_REFINE_SUBSET), axis=1)] if subset else []
    for pts in refine_sets + [q]:
        inl = np.abs(normal @ pts - offset) < threshold
        if np.count_nonzero(inl) < 3:
            break
        refined = _weighted_plane(pts, inl.astype(float))
        if hint is not None and abs(refined[0] @ hint) < cos_max:
            break  # the inlier band reached into another surface: keep the constrained plane
        normal, offset = refined
        if sigma_m is None:
            step = max(1, pts.shape[1] // _REFINE_SUBSET)
            e = normal @ pts[:, ::step] - offset
            sigma = max(_robust_sigma(e[inl[::step]]), min_sigma_m)
            threshold = threshold_sigmas * sigma
    offset += float(normal @ centre)
    e = normal @ pT - offset
    inliers = np.abs(e) < threshold
    n_in = int(np.count_nonzero(inliers))
    if n_in < 3:
        raise PerceptionError(f"plane fit found only {n_in} inliers among {n_pts} points")
    if hint is not None and normal @ hint < 0:
        normal, offset = -normal, -offset
    e_in = e[inliers]
    return PlaneFit(
        normal=normal,
        offset_m=float(offset),
        inlier_mask=inliers,
        sigma_m=float(sigma),
        threshold_m=float(threshold),
        residual_rms_m=float(np.sqrt(e_in @ e_in / n_in)),
        inlier_ratio=n_in / n_pts,
        mixing=best_share,
        n_hypotheses=n_scored,
        method=method,
    )
