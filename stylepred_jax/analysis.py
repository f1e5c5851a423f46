"""The paper's Table 1 analogue: how different motion is within a set, by NPSS (docs/results.md).

For a set of motion sequences (Euler angles, (S, T, E)), split it randomly in
two halves and compute NPSS between them, sequence by sequence (the i-th of
one half against the i-th of the other; the paper does not say how it pairs
them), `repeats` times with fresh splits. A larger value means the set's
motions differ more in their frequency content.
"""
from __future__ import annotations

import numpy as np

from stylepred_jax import metrics
from stylepred_jax.layout import FrameLayout

PAPER_TABLE1 = {"h36m_single_action": (0.9090, 0.0439), "h36m_all_actions": (2.3146, 0.1885),
                "stylized_walking": (1.1957, 0.1014)}


def draw_sequences(clips: list[np.ndarray], num: int, length: int, seed: int,
                   labels=None, only_label: int | None = None) -> np.ndarray:
  """`num` seeded windows of `length` frames: a clip uniformly (of `only_label`), then a start."""
  rng = np.random.default_rng(seed)
  idx = [i for i, c in enumerate(clips) if len(c) >= length
         and (only_label is None or labels[i] == only_label)]
  if not idx:
    raise ValueError(f"no clip has {length} frames" + (f" with label {only_label}" if only_label is not None else ""))
  out = []
  for _ in range(num):
    c = clips[idx[int(rng.integers(len(idx)))]]
    s = int(rng.integers(0, len(c) - length + 1))
    out.append(c[s:s + length])
  return np.stack(out).astype(np.float32)


def euler(windows: np.ndarray, layout: FrameLayout) -> np.ndarray:
  import jax.numpy as jnp
  return np.asarray(metrics.to_euler(jnp.asarray(windows), layout))


def npss_between_halves(seq_euler: np.ndarray, repeats: int = 10, seed: int = 0,
                        power: str = "real") -> tuple[float, float, list]:
  """(mean, std, values) of NPSS between random halves, paired sequence by sequence."""
  rng = np.random.default_rng(seed)
  n = len(seq_euler) // 2
  vals = []
  for _ in range(repeats):
    p = rng.permutation(len(seq_euler))
    vals.append(metrics.npss(seq_euler[p[:n]], seq_euler[p[n:2 * n]], power=power))
  return float(np.mean(vals)), float(np.std(vals)), vals


def expmaps(windows: np.ndarray, layout: FrameLayout) -> np.ndarray:
  """(S, T, D) frames -> (S, T, 3J) exp-maps of the scored joints (the Euler variant's twin)."""
  idx = [c for j in layout.scored_joints for c in layout.rot_columns[j]]
  return np.asarray(windows, np.float64)[..., idx]


def sensitivity(draw, layout: FrameLayout, seeds=(0, 1, 2, 3, 4), repeats: int = 10,
                draw_50hz=None) -> dict:
  """The Table 1 value of one set under equally plausible readings of the paper.

  `draw(seed)` returns (S, T, D) 25 Hz sequences; `draw_50hz(seed)` the same at 50 Hz
  (or None). Per reading, the mean over the draws `seeds` of the mean over
  `repeats` splits, and the range over draws: 25 Hz Euler real-part power (the
  default), |FFT|^2, exp-maps instead of Euler angles, 50 Hz.
  """
  readings = {"euler, Re(FFT)^2, 25 Hz": lambda k: (euler(draw(k), layout), "real"),
              "euler, |FFT|^2, 25 Hz": lambda k: (euler(draw(k), layout), "abs"),
              "exp-map, Re(FFT)^2, 25 Hz": lambda k: (expmaps(draw(k), layout), "real")}
  if draw_50hz is not None:
    readings["euler, Re(FFT)^2, 50 Hz"] = lambda k: (euler(draw_50hz(k), layout), "real")
  out = {}
  for name, make in readings.items():
    per_draw = []
    for k in seeds:
      x, power = make(k)
      per_draw.append(npss_between_halves(x, repeats, k, power)[0])
    out[name] = {"mean": float(np.mean(per_draw)), "min": float(np.min(per_draw)),
                 "max": float(np.max(per_draw)), "per_draw": per_draw}
  return out
