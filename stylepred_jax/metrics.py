"""Euler-angle error (Martinez et al. 2017 protocol; docs/protocols.md), MPJPE, intervals over units and seeds, NPSS.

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


def scored_horizons(fps: float, horizon: int) -> tuple[list[int], tuple[int, ...]]:
  """The table horizons (ms) a horizon of `horizon` frames at `fps` reaches, and their frame indices."""
  hms = [h for h in HORIZONS_MS if h * fps / 1000.0 <= horizon + 1e-9]
  return hms, horizon_frames(fps, hms)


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


def _unit_means(values: np.ndarray, clusters: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """(S, ...) window values -> (C, ...) per-unit window means and (C,) window counts."""
  ids, inv = np.unique(np.asarray(clusters), return_inverse=True)
  v = np.asarray(values, np.float64)
  sums = np.zeros((len(ids),) + v.shape[1:])
  np.add.at(sums, inv, v)
  counts = np.bincount(inv, minlength=len(ids)).astype(np.float64)
  return sums / counts.reshape((-1,) + (1,) * (v.ndim - 1)), counts


def t_quantile(df, level: float = 0.95):
  from scipy import stats
  return stats.t.ppf(0.5 + level / 2.0, df)


def interval(arms, clusters: np.ndarray, level: float = 0.95) -> dict:
  """Mean and t-interval of a signed sum of methods' window errors (docs/protocols.md "Intervals").

  `arms`: [(sign, (R, S, H) errors of R training seeds on the same S windows), ...];
  one arm is a method's summary, two arms (+A, -B) a paired difference. The estimate
  is the window mean of sum_arm sign * (seed mean). Its variance has one term for
  the test units (clips or sequences): with u_c the seed-averaged value of unit c
  and w_c its share of the windows, C/(C-1) sum_c w_c^2 (u_c - m)^2 on
  n_eff - 1 = 1/sum w_c^2 - 1 degrees of freedom (Kish); and one term per arm
  with R >= 2 seeds: the variance over its seeds of the window mean, / R, on R - 1
  degrees of freedom. The interval is m +- t(df) sqrt(v), df Welch-Satterthwaite's
  capped at the unit term's. Fewer than 2 units: no interval. Coverage measured in tests/test_coverage.py.
  """
  units, counts, seed_terms = None, None, []
  for sign, e in arms:
    e = np.asarray(e, np.float64)
    per_seed = np.stack([_unit_means(x, clusters)[0] for x in e])      # (R, C, H)
    if counts is None:
      counts = _unit_means(e[0][:, :1], clusters)[1]
    u = sign * per_seed.mean(0)
    units = u if units is None else units + u
    if e.shape[0] >= 2:
      w0 = counts / counts.sum()
      seed_means = np.einsum("c,rc...->r...", w0, per_seed)
      seed_terms.append((seed_means.var(0, ddof=1) / e.shape[0], e.shape[0] - 1))
  w = counts / counts.sum()
  m = np.einsum("c,c...->...", w, units)
  c = len(counts)
  out = {"mean": m, "n_units": c}
  if c < 2:
    out.update(lo=None, hi=None, se=None, df=None)
    return out
  n_eff = 1.0 / np.sum(w ** 2)
  v_unit = c / (c - 1.0) * np.einsum("c,c...->...", w ** 2, (units - m) ** 2)
  terms = [(v_unit, max(n_eff - 1.0, 1e-3))] + seed_terms
  v = sum(t for t, _ in terms)
  # Degrees of freedom: Welch-Satterthwaite's, but never more than the unit term's own
  # (with 2-3 units the unit variance is itself poorly known; uncapped, Satterthwaite's
  # df covered 89 % at 2 units x 5 seeds).
  den = sum(np.square(t) / d for t, d in terms)
  satt = np.where(den > 0, np.square(v) / np.where(den > 0, den, 1.0), terms[0][1])
  df = np.minimum(satt, terms[0][1])
  half = t_quantile(np.maximum(df, 1e-3), level) * np.sqrt(v)
  out.update(lo=m - half, hi=m + half, se=np.sqrt(v), df=df)
  return out


def p_value(iv: dict) -> np.ndarray | None:
  """Two-sided p of "mean = 0" under the interval's t reference (None without an interval)."""
  if iv.get("se") is None:
    return None
  from scipy import stats
  se = np.asarray(iv["se"])
  t = np.divide(np.abs(iv["mean"]), se, out=np.full_like(se, np.inf), where=se > 0)
  return np.where(se > 0, 2.0 * stats.t.sf(t, np.maximum(iv["df"], 1e-3)),
                  np.where(np.asarray(iv["mean"]) == 0, 1.0, 0.0))


def holm(pvalues) -> np.ndarray:
  """Holm's step-down adjustment of a family of p-values (any shape; None stays NaN)."""
  p = np.asarray([np.nan if x is None else x for x in np.ravel(np.asarray(pvalues, object))], float)
  order = np.argsort(np.where(np.isnan(p), np.inf, p))
  k = int(np.sum(~np.isnan(p)))
  adj = np.full_like(p, np.nan)
  running = 0.0
  for rank, i in enumerate(order[:k]):
    running = max(running, min(1.0, (k - rank) * p[i]))
    adj[i] = running
  return adj.reshape(np.shape(pvalues))


def _ci_list(iv: dict) -> list:
  if iv["lo"] is None:
    return [[None, None]] * int(np.size(iv["mean"]))
  return [[float(a), float(b)] for a, b in zip(np.ravel(iv["lo"]), np.ravel(iv["hi"]))]


def summarize(errors: np.ndarray, frames: tuple[int, ...], clusters: np.ndarray,
              seed: int = 0) -> dict:
  """(S, T) per-frame errors of S windows -> the summary every table and JSON uses.

  `{"mean": [H], "ci95": [[lo, hi]] * H, "n": S, "n_clusters": C}`: the mean over
  windows at each scored frame and its 95% t-interval over the C independent units
  (`interval`; one unit: no interval). `seed` is unused (the interval is not
  resampled) and kept for callers of the earlier bootstrap version.
  """
  e = np.asarray(errors)[:, list(frames)]
  clusters = np.asarray(clusters)
  if len(clusters) != len(e):
    raise ValueError(f"summarize: {len(e)} windows but {len(clusters)} cluster ids")
  iv = interval([(1.0, e[None])], clusters)
  return {"mean": e.mean(0).tolist(), "ci95": _ci_list(iv), "n": int(e.shape[0]),
          "n_clusters": int(iv["n_units"])}


def paired_summary(errors_a: np.ndarray, errors_b: np.ndarray, frames: tuple[int, ...],
                   clusters: np.ndarray, seed: int = 0) -> dict:
  """A minus B on the same windows: per-horizon mean difference and its t-interval.

  `excludes_zero[h]` is True where the interval lies entirely on one side of 0
  (unadjusted); `p[h]` is its two-sided p-value, for a multiple-comparison
  correction over a table (`holm`). Negative means A has the lower error.
  """
  a, b = np.asarray(errors_a), np.asarray(errors_b)
  if a.shape != b.shape:
    raise ValueError(f"paired_summary: shapes differ, {a.shape} vs {b.shape}")
  return seed_paired_summary(a[None], b[None], frames, clusters)


def seed_summary(errors: np.ndarray, frames: tuple[int, ...], clusters: np.ndarray) -> dict:
  """(R, S, T) errors of R training seeds on the same S windows -> a seed-aware summary.

  The `summarize` keys, with `mean` the seed-averaged window mean and `ci95` covering
  seed and test-unit variation (`interval`), plus `n_seeds`, `seed_sd` (per horizon,
  the sd over seeds of the window-mean error; None for one seed) and `seed_means`.
  """
  e = np.asarray(errors, np.float64)[:, :, list(frames)]
  iv = interval([(1.0, e)], clusters)
  per_seed = e.mean(1)
  return {"mean": np.asarray(iv["mean"]).tolist(), "ci95": _ci_list(iv), "n": int(e.shape[1]),
          "n_clusters": int(iv["n_units"]), "n_seeds": int(e.shape[0]),
          "seed_sd": per_seed.std(0, ddof=1).tolist() if e.shape[0] > 1 else None,
          "seed_means": per_seed.tolist()}


def seed_paired_summary(errors_a: np.ndarray, errors_b: np.ndarray, frames: tuple[int, ...],
                        clusters: np.ndarray) -> dict:
  """A - B from (R_A, S, T) and (R_B, S, T) errors on the same windows, seed-aware.

  Adds `p` (two-sided, unadjusted), `excludes_zero`, `n_seeds` [R_A, R_B] and
  `share_a_lower`: per horizon, the share of seed pairs (A_i, B_j) in which A's
  window-mean error is the lower.
  """
  a = np.asarray(errors_a, np.float64)[:, :, list(frames)]
  b = np.asarray(errors_b, np.float64)[:, :, list(frames)]
  if a.shape[1:] != b.shape[1:]:
    raise ValueError(f"paired_summary: shapes differ, {a.shape[1:]} vs {b.shape[1:]}")
  iv = interval([(1.0, a), (-1.0, b)], clusters)
  ci = _ci_list(iv)
  p = p_value(iv)
  ma, mb = a.mean(1), b.mean(1)
  share = (ma[:, None] < mb[None, :]).mean((0, 1))
  return {"mean": np.asarray(iv["mean"]).tolist(), "ci95": ci, "n": int(a.shape[1]),
          "n_clusters": int(iv["n_units"]),
          "excludes_zero": [bool(lo is not None and (lo > 0 or hi < 0)) for lo, hi in ci],
          "p": None if p is None else [float(x) for x in p],
          "n_seeds": [int(a.shape[0]), int(b.shape[0])], "share_a_lower": share.tolist()}


def npss(pred: np.ndarray, gt: np.ndarray, power: str = "real") -> float:
  """Normalized Power Spectrum Similarity (Gopalakrishnan et al., CVPR 2019).

  (S, T, D) Euler angles of predictions and ground truth. Per (sequence,
  dimension): the power is the squared real part of the FFT over time, each
  spectrum is normalised to sum 1 (an all-zero spectrum stays 0), cumulated
  over frequency, and the EMD is the L1 distance of the two cumulative
  sums. NPSS is the mean EMD weighted by the ground truth's total power.
  Lower is better; 0 for identical spectra. `power="abs"` uses |FFT|^2 instead
  (a reading of the definition the reference code does not use).
  """
  pred, gt = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
  if pred.shape != gt.shape or pred.ndim != 3:
    raise ValueError(f"npss: expected two (S, T, D) arrays of one shape, got {pred.shape}, {gt.shape}")
  part = {"real": np.real, "abs": np.abs}[power]
  p_pow = part(np.fft.fft(pred, axis=1)) ** 2
  g_pow = part(np.fft.fft(gt, axis=1)) ** 2
  p_tot, g_tot = p_pow.sum(1, keepdims=True), g_pow.sum(1, keepdims=True)
  p_norm = np.divide(p_pow, p_tot, out=np.zeros_like(p_pow), where=p_tot > 0)
  g_norm = np.divide(g_pow, g_tot, out=np.zeros_like(g_pow), where=g_tot > 0)
  emd = np.abs(np.cumsum(p_norm, 1) - np.cumsum(g_norm, 1)).sum(1)          # (S, D)
  w = g_tot[:, 0]
  if w.sum() <= 0:
    return 0.0
  return float((emd * w).sum() / w.sum())


# The 3D protocol (docs/protocols.md "mpjpe"): joints of Martinez's 32-joint tree.
PREDICTED = (2, 3, 4, 5, 7, 8, 9, 10, 12, 13, 14, 15, 17, 18, 19, 21, 22, 25, 26, 27, 29, 30)
DUPLICATES = (16, 20, 23, 24, 28, 31)
TWINS = (13, 19, 22, 13, 27, 30)


def fill_skeleton(pred22: np.ndarray, gt32: np.ndarray) -> np.ndarray:
  """(..., 22, 3) predicted joints + (..., 32, 3) ground truth -> (..., 32, 3) scored skeleton."""
  out = np.array(gt32, copy=True)
  out[..., list(PREDICTED), :] = pred22
  out[..., list(DUPLICATES), :] = out[..., list(TWINS), :]
  return out


def mpjpe(pred32: np.ndarray, gt32: np.ndarray) -> np.ndarray:
  """(S, T, 32, 3) predicted and true positions in mm -> (S, T) MPJPE over all 32 joints.

  The prediction's non-predicted joints are replaced first (`fill_skeleton`), so
  any 32-joint prediction (from exp-maps through FK) is scored like a 22-joint one.
  """
  filled = fill_skeleton(np.asarray(pred32)[..., list(PREDICTED), :], gt32)
  return np.linalg.norm(filled - np.asarray(gt32), axis=-1).mean(-1)
