"""`srnn`: the Martinez / SRNN Euler protocol on Human3.6M (docs/protocols.md).

For each available action and each n in `config.eval.srnn_windows` (8: the
published protocol; 256: 128 per subaction), the seeded windows of
`data.h36m.srnn_windows`, cut from the given dataset's test clips: 50
conditioning frames, 25 targets. Actions whose clips are missing are listed
in the set's `missing`, not fatal. The independent unit is the (action,
subaction) sequence: 2 per action.
"""
from __future__ import annotations

import numpy as np

from stylepred_jax.data import h36m
from stylepred_jax.data.pipeline import MotionDataset
from stylepred_jax.evaluation.registry import register_protocol
from stylepred_jax.evaluation.common import WindowSet


@register_protocol("srnn")
def windows(dataset: MotionDataset, config, split: str = "test") -> list[WindowSet]:
  """The registered form: `window_sets` with the keys of `config.eval` and `config.data`."""
  e = config.eval
  return window_sets(dataset, tuple(e.srnn_windows), int(e.past), int(e.horizon),
                     int(config.data.srnn_subject), bool(e.wrap_euler), split)


def window_sets(dataset: MotionDataset, nums: tuple[int, ...], past: int, horizon: int,
                subject: int = 5, wrap_euler: bool = False, split: str = "test",
                prefix: str = "srnn", metric: str = "euler") -> list[WindowSet]:
  """One set `{prefix}{n}` per n in `nums`: n seeded windows per action of `subject`."""
  if split != "test":
    raise ValueError(f"the srnn protocol scores the test subject only, not split {split!r}")
  out = []
  for num in nums:
    wins, labs, units, missing = [], [], [], []
    for a in dataset.label_names:
      try:
        w, sub = h36m.srnn_windows(dataset, a, num=int(num), subject=int(subject))
      except h36m.H36MFileError as err:
        missing.append({"action": a, "reason": str(err)})
        continue
      li = dataset.label_names.index(a)
      wins.append(w)
      labs.append(np.full(len(w), li, np.int32))
      units.append(li * 2 + sub - 1)
    if not wins:
      raise ValueError(f"srnn protocol: no action of {list(dataset.label_names)} has both test "
                       f"clips in dataset {dataset.name!r}: {missing}")
    out.append(WindowSet(f"{prefix}{int(num)}", np.concatenate(wins), np.concatenate(labs),
                         np.concatenate(units).astype(np.int64), dataset.label_names,
                         int(past), int(horizon), dataset.fps, bool(wrap_euler), missing,
                         metric=metric))
  return out
