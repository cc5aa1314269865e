"""Image and classification metrics of a comparison.

References
----------
Wang, Bovik, Sheikh & Simoncelli (2004), "Image quality assessment: from error
visibility to structural similarity", IEEE TIP 13(4), doi:10.1109/TIP.2003.819861.
Andersson et al. (2020), "FLIP: A Difference Evaluator for Alternating Images", HPG,
doi:10.1145/3406183 (the ``flip-evaluator`` package).
"""

from __future__ import annotations

import numpy as np


def ssim(reference: np.ndarray, test: np.ndarray) -> tuple[float, np.ndarray]:
    """Mean SSIM and its per-pixel map (averaged over channels) of two linear RGB images.

    Notes
    -----
    scikit-image's defaults are not the paper's SSIM; Wang et al.'s settings are a
    Gaussian window with sigma 1.5, population covariance and an explicit data range.
    """
    from skimage.metrics import structural_similarity

    a = np.clip(reference, 0, 1).astype(np.float64)
    b = np.clip(test, 0, 1).astype(np.float64)
    mean, full = structural_similarity(
        a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=1.0, channel_axis=2, full=True
    )
    return float(mean), full.mean(axis=2)


def flip(reference: np.ndarray, test: np.ndarray) -> tuple[float, np.ndarray]:
    """Mean FLIP error and its map (LDR, linear inputs given as sRGB-encoded)."""
    import flip_evaluator

    def srgb(x: np.ndarray) -> np.ndarray:
        x = np.clip(x, 0, 1)
        return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055).astype(np.float32)

    err, mean, _ = flip_evaluator.evaluate(srgb(reference), srgb(test), "LDR", applyMagma=False)
    return float(mean), np.asarray(err, np.float32).reshape(reference.shape[:2])


def abs_diff_stats(reference: np.ndarray, test: np.ndarray, threshold: float = 2 / 255) -> dict[str, float]:
    """Absolute difference per pixel (largest channel) of clamped images: mean, p99, max, and
    the share over ``threshold``."""
    d = np.abs(np.clip(reference, 0, 1) - np.clip(test, 0, 1)).max(axis=2)
    return {
        "mean": float(d.mean()),
        "p99": float(np.percentile(d, 99)),
        "max": float(d.max()),
        "over_threshold": float((d > threshold).mean()),
    }


def id_agreement(reference: np.ndarray, test: np.ndarray, decided: np.ndarray | None = None) -> float:
    """Share of pixels showing the same primitive (or both background), among the
    ``decided`` ones (default all: a renderer may leave pixels it cannot name out)."""
    if decided is None:
        return float((reference == test).mean())
    return float((reference == test)[decided].mean()) if decided.any() else 1.0


def silhouette_iou(reference: np.ndarray, test: np.ndarray) -> float:
    """Intersection over union of the foreground (anything but background) masks."""
    a, b = reference != -1, test != -1
    union = (a | b).sum()
    return float((a & b).sum() / union) if union else 1.0
