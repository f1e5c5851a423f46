"""Euler-angle error (Martinez et al. 2017 protocol; docs/protocols.md) cluster-bootstrap CIs, paired differences, NPSS.

The error of a predicted sequence against its ground truth, both in the
dataset's full (un-normalised) layout: each scored joint's exp-map ->
rotation matrix -> Martinez Euler angles; only the dimensions whose
ground-truth std over the predicted frames exceeds 1e-4 count; per frame, the
L2 norm of the Euler difference over those dimensions.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from stylepred_jax import rotations
from stylepred_jax.layout import FrameLayout

HORIZONS_MS = (80, 160, 320, 400, 560, 1000)
NPSS_MS = 1000          # evaluations report NPSS over the first second of the predicted future


def npss_frames(fps: float, horizon: int) -> int:
  """Frames of the predicted future that NPSS covers: the first `NPSS_MS` (or all, if fewer)."""
  return min(int(horizon), int(round(NPSS_MS * fps / 1000.0)))


def horizon_frames(fps: float, horizons_ms=HORIZONS_MS) -> tuple[int, ...]:
  """0-based frame indices of the horizons: 80 ms at 25 Hz is frame 2 -> index 1."""
  out = []
  for ms in horizons_ms:
    k = ms * fps / 1000.0
    if abs(k - round(k)) > 1e-6:
      raise ValueError(f"horizon {ms} ms is not a whole frame at {fps} Hz")
    out.append(int(round(k)) - 1)
  return tuple(out)


def to_euler(frames: jnp.ndarray, layout: FrameLayout) -> jnp.ndarray:
  """(..., D) full-layout frames -> (..., 3 * len(scored_joints)) Martinez Euler angles."""
  idx = np.asarray([layout.rot_columns[j] for j in layout.scored_joints], np.int32)
  if (idx < 0).any():
    raise ValueError("to_euler needs the full layout (no dropped rotation columns)")
  r = frames[..., idx]                                   # (..., J, 3)
  e = rotations.expmap_to_euler_martinez(r)
  return e.reshape(*e.shape[:-2], -1)


@functools.partial(jax.jit, static_argnames=("wrap",))
def euler_error_from_angles(pred_e: jnp.ndarray, gt_e: jnp.ndarray, wrap: bool = False) -> jnp.ndarray:
  """(S, T, E) Euler angles -> (S, T) per-frame errors with the per-sequence std mask.

  `wrap=True` takes each angle difference modulo 2 pi into [-pi, pi]. The
  Martinez protocol does not (and must not, to reproduce published numbers);
  BVH skeletons whose rest pose puts joints near +-180 degrees need it, or
  two nearly identical poses can score ~2 pi.
  """
  mask = jnp.std(gt_e, axis=1, keepdims=True) > 1e-4
  d = gt_e - pred_e
  if wrap:
    d = jnp.arctan2(jnp.sin(d), jnp.cos(d))
  return jnp.sqrt(jnp.sum(jnp.where(mask, jnp.square(d), 0.0), axis=-1))


def euler_error(pred: jnp.ndarray, gt: jnp.ndarray, layout: FrameLayout,
                wrap: bool = False) -> jnp.ndarray:
  """(S, T, D) predictions and ground truth -> (S, T) per-frame Euler errors."""
  return euler_error_from_angles(to_euler(pred, layout), to_euler(gt, layout), wrap=wrap)


def cluster_bootstrap_ci(values: np.ndarray, clusters: np.ndarray, num_resamples: int = 2000,
                         seed: int = 0, level: float = 0.95) -> np.ndarray:
  """Percentile cluster bootstrap of the mean over windows: (S, H) values -> (H, 2).

  Windows cut from one clip (or one H3.6M subsequence) are not independent.
  Each resample draws the *clusters* with replacement and takes all windows
  of the drawn clusters, so the interval reflects the number of independent
  units, not the number of overlapping windows. With one window per cluster
  this is the ordinary bootstrap.
  """
  v = np.asarray(values, np.float64)
  ids, inv = np.unique(np.asarray(clusters), return_inverse=True)
  c = len(ids)
  sums = np.zeros((c,) + v.shape[1:])
  np.add.at(sums, inv, v)
  counts = np.bincount(inv, minlength=c).astype(np.float64)
  rng = np.random.default_rng(seed)
  draw = rng.integers(0, c, size=(num_resamples, c))
  w = np.zeros((num_resamples, c))                       # how often each cluster was drawn
  np.add.at(w, (np.arange(num_resamples)[:, None], draw), 1.0)
  means = (w @ sums.reshape(c, -1)) / (w @ counts)[:, None]
  means = means.reshape((num_resamples,) + v.shape[1:])
  a = (1.0 - level) / 2.0
  return np.stack([np.quantile(means, a, axis=0), np.quantile(means, 1 - a, axis=0)], -1)


def summarize(errors: np.ndarray, frames: tuple[int, ...], clusters: np.ndarray,
              seed: int = 0) -> dict:
  """(S, T) per-frame errors of S windows -> the summary every table and JSON uses.

  `{"mean": [H], "ci95": [[lo, hi]] * H, "n": S, "n_clusters": C}`: the mean
  over windows at each scored frame and its 95% cluster-bootstrap interval.
  """
  e = np.asarray(errors)[:, list(frames)]
  clusters = np.asarray(clusters)
  if len(clusters) != len(e):
    raise ValueError(f"summarize: {len(e)} windows but {len(clusters)} cluster ids")
  n_clusters = int(len(np.unique(clusters)))
  # One independent unit carries no information about the spread: no interval.
  ci = (cluster_bootstrap_ci(e, clusters, seed=seed).tolist() if n_clusters >= 2
        else [[None, None]] * e.shape[1])
  return {"mean": e.mean(0).tolist(), "ci95": ci, "n": int(e.shape[0]), "n_clusters": n_clusters}


def paired_summary(errors_a: np.ndarray, errors_b: np.ndarray, frames: tuple[int, ...],
                   clusters: np.ndarray, seed: int = 0) -> dict:
  """A minus B on the same windows: per-horizon mean difference, cluster-bootstrap CI.

  `excludes_zero[h]` is True where the interval lies entirely on one side of
  0: there the data support "A differs from B" at that horizon. Negative
  means A has the lower error.
  """
  a, b = np.asarray(errors_a), np.asarray(errors_b)
  if a.shape != b.shape:
    raise ValueError(f"paired_summary: shapes differ, {a.shape} vs {b.shape}")
  s = summarize(a - b, frames, clusters, seed)
  s["excludes_zero"] = [bool(lo is not None and (lo > 0 or hi < 0)) for lo, hi in s["ci95"]]
  return s


def npss(pred: np.ndarray, gt: np.ndarray) -> float:
  """Normalized Power Spectrum Similarity (Gopalakrishnan et al., CVPR 2019).

  (S, T, D) Euler angles of predictions and ground truth. Per (sequence,
  dimension): the power is the squared real part of the FFT over time, each
  spectrum is normalised to sum 1 (an all-zero spectrum stays 0), cumulated
  over frequency, and the EMD is the L1 distance of the two cumulative
  sums. NPSS is the mean EMD weighted by the ground truth's total power.
  Lower is better; 0 for identical spectra.
  """
  pred, gt = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
  if pred.shape != gt.shape or pred.ndim != 3:
    raise ValueError(f"npss: expected two (S, T, D) arrays of one shape, got {pred.shape}, {gt.shape}")
  p_pow = np.real(np.fft.fft(pred, axis=1)) ** 2
  g_pow = np.real(np.fft.fft(gt, axis=1)) ** 2
  p_tot, g_tot = p_pow.sum(1, keepdims=True), g_pow.sum(1, keepdims=True)
  p_norm = np.divide(p_pow, p_tot, out=np.zeros_like(p_pow), where=p_tot > 0)
  g_norm = np.divide(g_pow, g_tot, out=np.zeros_like(g_pow), where=g_tot > 0)
  emd = np.abs(np.cumsum(p_norm, 1) - np.cumsum(g_norm, 1)).sum(1)          # (S, D)
  w = g_tot[:, 0]
  if w.sum() <= 0:
    return 0.0
  return float((emd * w).sum() / w.sum())
