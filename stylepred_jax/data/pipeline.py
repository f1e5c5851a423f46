"""Clips -> normalisation statistics (train split only) -> windows -> batches.

Batches come from a numpy generator whose whole state is one integer, the
global step: data pass `p` visits the windows in the permutation drawn from
`default_rng([seed, p])`, so resuming at step `s` replays exactly what an
uninterrupted run would have seen from step `s` on. (A data pass is not an
epoch: epochs are 1/num_epochs of a run, `train.RunLength`.)
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Iterator, Sequence

import numpy as np

from stylepred_jax.layout import FrameLayout


def root_velocity(pos: np.ndarray, fps: float) -> np.ndarray:
  """Root velocity by backward finite difference (units per second); frame 0 copies frame 1."""
  v = np.zeros_like(pos)
  v[1:] = (pos[1:] - pos[:-1]) * fps
  if len(pos) > 1:
    v[0] = v[1]
  return v


@dataclasses.dataclass
class MotionDataset:
  """Clips of one dataset, split by clip.

  `clips[split]` is a list of (T_i, D) float32 arrays in `layout` order,
  `labels[split]` the style (or action) index of each clip, `names[split]`
  a human-readable id per clip; `missing_files` lists expected files that
  were not found; `skeleton` is the dataset's kinematic tree as a BVH
  template and `to_motion(frames)` turns raw (T, D) frames in `layout` into a
  `bvh.BVHMotion` on it (forward kinematics, plots, BVH export);
  `positions(frames)` (datasets with a 3D protocol) maps raw (..., D) frames
  to the (..., 3J) joint positions in metres that position-space models
  (siMLPe) see.
  """
  name: str
  layout: FrameLayout
  fps: float
  label_names: tuple[str, ...]
  clips: dict[str, list[np.ndarray]]
  labels: dict[str, list[int]]
  names: dict[str, list[str]]
  missing_files: list[str] = dataclasses.field(default_factory=list)
  skeleton: object = None
  to_motion: Callable[[np.ndarray], object] | None = None
  positions: Callable[[np.ndarray], np.ndarray] | None = None
  skipped_files: list = dataclasses.field(default_factory=list)   # [{"file", "reason"}] (on_bad_file=skip)
  label_one_hot: bool = False
  raw_columns: tuple[int, ...] = ()   # columns the normaliser passes through unscaled (one-hot)


# The label one-hot (Martinez's "sup." input) is this one transform: `with_label_one_hot`
# applies it to a dataset once (config.data.label_one_hot), `append_one_hot` is its
# formula, `strip_one_hot` removes it. Everything else sees ordinary frames.

def append_one_hot(windows: np.ndarray, label, num_labels: int) -> np.ndarray:
  """(..., T, D) -> (..., T, D + num_labels) with `label`'s one-hot on every frame.

  `label` is one int, or one per leading index of `windows`.
  """
  lab = np.asarray(label)
  oh = np.zeros(windows.shape[:-1] + (num_labels,), windows.dtype)
  np.put_along_axis(oh, np.broadcast_to(lab.reshape(lab.shape + (1,) * (oh.ndim - lab.ndim)),
                                        oh.shape[:-1] + (1,)), 1.0, axis=-1)
  return np.concatenate([windows, oh], -1)


def with_label_one_hot(ds: MotionDataset) -> MotionDataset:
  """Append each clip's label as a one-hot to every frame (Martinez's "sup." input).

  The extra columns belong to no layout field, so they are predicted (with
  the model's residual, as in Martinez et al.) but never scored.
  """
  n = len(ds.label_names)
  clips = {k: [append_one_hot(c, l, n) for c, l in zip(v, ds.labels[k])] for k, v in ds.clips.items()}
  layout = dataclasses.replace(ds.layout, dim=ds.layout.dim + n)
  raw = tuple(range(ds.layout.dim, ds.layout.dim + n))
  return dataclasses.replace(ds, clips=clips, layout=layout, label_one_hot=True, raw_columns=raw)


def strip_one_hot(frames: np.ndarray, ds: MotionDataset) -> np.ndarray:
  """Frames of `ds` without its one-hot columns (unchanged when it has none)."""
  return frames[..., :ds.layout.dim - len(ds.label_names)] if ds.label_one_hot else frames


def split_by_clip(labels: Sequence[int], seed: int, ratios=(5, 1, 1)) -> dict[str, list[int]]:
  """Seeded train/val/test split of clip indices, by clip, within each label.

  Each label's clips are shuffled and cut in proportion `ratios`, with at
  least one test and one validation clip when the label has three or more.
  """
  labels = np.asarray(labels)
  rng = np.random.default_rng(seed)
  out = {"train": [], "val": [], "test": []}
  total = float(sum(ratios))
  for lab in np.unique(labels):
    idx = rng.permutation(np.flatnonzero(labels == lab))
    n = len(idx)
    n_test = max(1, int(round(n * ratios[2] / total))) if n >= 3 else 0
    n_val = max(1, int(round(n * ratios[1] / total))) if n >= 3 else 0
    n_train = n - n_val - n_test
    out["train"] += idx[:n_train].tolist()
    out["val"] += idx[n_train:n_train + n_val].tolist()
    out["test"] += idx[n_train + n_val:].tolist()
  return {k: sorted(v) for k, v in out.items()}


@dataclasses.dataclass(frozen=True)
class Normalizer:
  """Per-dimension z-scoring; dimensions with train std < `min_std` are dropped.

  Dropped dimensions are re-inserted at their training mean by `denormalize`
  (the Martinez convention; docs/data.md).
  """
  mean: np.ndarray
  std: np.ndarray
  kept: np.ndarray  # int indices of kept dims

  @classmethod
  def fit(cls, clips: Sequence[np.ndarray], min_std: float = 1e-4, exclude: Sequence[int] = (),
          raw: Sequence[int] = ()) -> "Normalizer":
    """Statistics of the training frames.

    `exclude`: columns the model never sees (re-inserted at their mean).
    `raw`: columns kept as they are (mean 0, std 1), e.g. a 0/1 label one-hot,
    which Martinez et al. feed unscaled.
    """
    if not clips:
      raise ValueError("cannot fit normalisation statistics: the train split has no clips")
    x = np.concatenate([np.asarray(c, np.float64) for c in clips], 0)
    mean, std = x.mean(0), x.std(0)
    bad = np.flatnonzero(~(np.isfinite(mean) & np.isfinite(std)))
    if len(bad):
      raise ValueError(f"normalisation statistics are not finite for dims {bad.tolist()} "
                       f"(a non-finite or huge value in the training frames)")
    raw = np.asarray(raw, np.int64)
    mean[raw], std[raw] = 0.0, 1.0
    keep = std >= min_std
    keep[np.asarray(exclude, np.int64)] = False
    kept = np.flatnonzero(keep)
    std = np.where(std < min_std, 1.0, std)
    return cls(mean.astype(np.float32), std.astype(np.float32), kept.astype(np.int32))

  def normalize(self, x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, np.float32)
    return ((x - self.mean) / self.std)[..., self.kept]

  def denormalize(self, y):
    """Works on numpy or jax arrays: (..., len(kept)) -> (..., D)."""
    import jax.numpy as jnp
    xp = jnp if not isinstance(y, np.ndarray) else np
    full = xp.broadcast_to(xp.asarray(self.mean), y.shape[:-1] + self.mean.shape)
    vals = y * self.std[self.kept] + self.mean[self.kept]
    if xp is np:
      full = full.copy()
      full[..., self.kept] = vals
      return full
    return full.at[..., self.kept].set(vals)

  def reduced_layout(self, layout: FrameLayout) -> FrameLayout:
    return layout.select(self.kept)

  def state_dict(self) -> dict[str, list]:
    return dict(mean=self.mean.tolist(), std=self.std.tolist(), kept=self.kept.tolist())

  @classmethod
  def from_state_dict(cls, d) -> "Normalizer":
    return cls(np.asarray(d["mean"], np.float32), np.asarray(d["std"], np.float32),
               np.asarray(d["kept"], np.int32))


class WindowSampler:
  """All windows of `length` frames (stride 1) of a list of clips, in batches.

  The frames of all clips live in one contiguous array; a window is a start
  offset into it, so a batch is one fancy-indexing gather.
  """

  def __init__(self, clips: Sequence[np.ndarray], labels: Sequence[int], length: int,
               batch_size: int, seed: int):
    if length < 2:
      raise ValueError(f"window length must be >= 2, got {length}")
    self.length, self.batch_size, self.seed = length, batch_size, seed
    starts, labs, offset = [], [], 0
    for clip, lab in zip(clips, labels):
      n = len(clip) - length + 1
      if n > 0:
        starts.append(offset + np.arange(n))
        labs.append(np.full(n, lab))
      offset += len(clip)
    if not starts:
      raise ValueError(f"no clip is at least {length} frames long; lower "
                       f"config.model.num_cond or config.train.unroll")
    self.frames = np.concatenate(clips, 0).astype(np.float32)
    self.starts = np.concatenate(starts).astype(np.int64)
    self.window_labels = np.concatenate(labs).astype(np.int32)
    self.steps_per_pass = len(self.starts) // batch_size
    if self.steps_per_pass < 1:
      raise ValueError(f"{len(self.starts)} windows are fewer than one batch of {batch_size}; "
                       f"lower config.train.batch_size")
    self._perm_epoch, self._perm = -1, None

  @property
  def num_windows(self) -> int:
    return len(self.starts)

  def _permutation(self, data_pass: int) -> np.ndarray:
    if data_pass != self._perm_epoch:
      self._perm = np.random.default_rng([self.seed, data_pass]).permutation(len(self.starts))
      self._perm_epoch = data_pass
    return self._perm

  def batch(self, step: int) -> dict[str, np.ndarray]:
    """The batch of global step `step` (pure function of `step` and the seed)."""
    data_pass, i = divmod(step, self.steps_per_pass)
    sel = self._permutation(data_pass)[i * self.batch_size:(i + 1) * self.batch_size]
    idx = self.starts[sel][:, None] + np.arange(self.length)[None]
    return {"frames": self.frames[idx], "label": self.window_labels[sel]}

  def iterate(self, start_step: int = 0) -> Iterator[dict[str, np.ndarray]]:
    step = start_step
    while True:
      yield self.batch(step)
      step += 1


class MartinezSampler(WindowSampler):
  """Martinez et al.'s batches: per row, a training clip uniformly, then a start in [16, n - length).

  A pure function of (seed, step) like `WindowSampler`; clips too short for
  that range are not drawn. Every clip is equally likely, whatever its length.
  """

  FIRST = 16

  def __init__(self, clips, labels, length, batch_size, seed):
    super().__init__(clips, labels, length, batch_size, seed)
    offs = np.cumsum([0] + [len(c) for c in clips])[:-1]
    ok = [i for i, c in enumerate(clips) if len(c) - length > self.FIRST]
    if not ok:
      raise ValueError(f"martinez sampler: no training clip is longer than {length + self.FIRST} frames")
    self._offsets = offs[ok]
    self._lengths = np.asarray([len(clips[i]) for i in ok])
    self._labels = np.asarray(labels)[ok].astype(np.int32)

  def batch(self, step: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng([self.seed, 1, step])
    c = rng.integers(0, len(self._offsets), self.batch_size)
    start = rng.integers(self.FIRST, self._lengths[c] - self.length)
    idx = (self._offsets[c] + start)[:, None] + np.arange(self.length)[None]
    return {"frames": self.frames[idx], "label": self._labels[c]}


def sample_windows(clips: Sequence[np.ndarray], labels: Sequence[int], length: int,
                   per_label: int, seed: int, with_clips: bool = False):
  """Seeded evaluation windows: `per_label` windows of each label, (S, length, D), and labels (S,).

  For each label a fresh `default_rng([seed, label])` draws a clip (uniformly
  over that label's clips long enough) and a start within it.
  `with_clips=True` also returns each window's clip index (its independent unit).
  """
  labels = np.asarray(labels)
  out, labs, src = [], [], []
  for lab in np.unique(labels):
    ok = [i for i in np.flatnonzero(labels == lab) if len(clips[i]) >= length]
    if not ok:
      raise ValueError(f"label {lab}: no evaluation clip has {length} frames")
    rng = np.random.default_rng([seed, int(lab)])
    for _ in range(per_label):
      ci = ok[int(rng.integers(len(ok)))]
      c = clips[ci]
      s = int(rng.integers(0, len(c) - length + 1))
      out.append(c[s:s + length])
      labs.append(lab)
      src.append(ci)
  res = np.stack(out).astype(np.float32), np.asarray(labs, np.int32)
  if with_clips:
    return res + (np.asarray(src, np.int32),)
  return res
