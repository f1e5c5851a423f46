"""`labelled`: seeded windows per label from a split's clips (paper Table 4 per style).

For each entry n of `config.eval.windows_per_label` a set `labelled{n}` holds
n windows of each label (style or action), drawn clip-uniformly by
`data.pipeline.sample_windows`. The independent unit is the clip.
"""
from __future__ import annotations

import numpy as np

from stylepred_jax.data.pipeline import MotionDataset, sample_windows
from stylepred_jax.evaluation.registry import register_protocol
from stylepred_jax.evaluation.common import WindowSet


@register_protocol("labelled")
def windows(dataset: MotionDataset, config, split: str = "test") -> list[WindowSet]:
  """One set per entry of `config.eval.windows_per_label` (`window_set` with the eval keys)."""
  e = config.eval
  return [window_set(dataset, split, int(n), int(e.past), int(e.horizon), int(e.seed),
                     bool(e.wrap_euler)) for n in tuple(e.windows_per_label)]


def window_set(dataset: MotionDataset, split: str, windows_per_label: int, past: int, horizon: int,
               seed: int = 0, wrap_euler: bool = False) -> WindowSet:
  """`labelled{n}`: n seeded windows of past + horizon frames per label from `split`'s clips."""
  if not dataset.clips[split]:
    raise ValueError(f"evaluation: the {split!r} split of dataset {dataset.name!r} has no clips")
  w, labs, clip = sample_windows(dataset.clips[split], dataset.labels[split], past + horizon,
                                 int(windows_per_label), int(seed), with_clips=True)
  return WindowSet(f"labelled{int(windows_per_label)}", w, labs, clip.astype(np.int64),
                   dataset.label_names, past, horizon, dataset.fps, bool(wrap_euler))
