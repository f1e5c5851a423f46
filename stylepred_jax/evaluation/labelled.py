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
  e = config.eval
  past, horizon = int(e.past), int(e.horizon)
  if not dataset.clips[split]:
    raise ValueError(f"evaluation: the {split!r} split of dataset {dataset.name!r} has no clips")
  out = []
  for n in tuple(e.windows_per_label):
    w, labs, clip = sample_windows(dataset.clips[split], dataset.labels[split], past + horizon,
                                   int(n), int(e.seed), with_clips=True)
    out.append(WindowSet(f"labelled{int(n)}", w, labs, clip.astype(np.int64), dataset.label_names,
                         past, horizon, dataset.fps, bool(e.wrap_euler)))
  return out
