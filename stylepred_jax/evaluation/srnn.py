"""`srnn`: the Martinez / SRNN Euler protocol on Human3.6M (docs/protocols.md).

For each available action and each n in `config.eval.srnn_windows` (8: the
published protocol; 256: 128 per subaction), the seeded windows of
`data.h36m.srnn_test_windows`: 50 conditioning frames, 25 targets. Actions
whose files are missing are listed in the set's `missing`, not fatal. The
independent unit is the (action, subaction) sequence: 2 per action.
"""
from __future__ import annotations

import numpy as np

from stylepred_jax.data import h36m
from stylepred_jax.data.pipeline import MotionDataset, append_one_hot
from stylepred_jax.evaluation.registry import register_protocol
from stylepred_jax.evaluation.common import WindowSet


@register_protocol("srnn")
def windows(dataset: MotionDataset, config, split: str = "test") -> list[WindowSet]:
  return window_sets(dataset, config, tuple(config.eval.srnn_windows), split)


def window_sets(dataset: MotionDataset, config, nums: tuple[int, ...], split: str = "test",
                prefix: str = "srnn", metric: str = "euler") -> list[WindowSet]:
  """One set `{prefix}{n}` per n in `nums`: n seeded windows per action of the test subject."""
  if split != "test":
    raise ValueError(f"the srnn protocol scores the test subject only, not split {split!r}")
  d, e = config.data, config.eval
  cache = d.cache_dir or ""
  cache = None if cache == "none" else cache
  out = []
  for num in nums:
    wins, labs, units, missing = [], [], [], []
    for a in dataset.label_names:
      try:
        w, sub = h36m.srnn_test_windows(d.root, a, num=int(num), cache_dir=cache,
                                        subject=int(d.srnn_subject), with_subactions=True)
      except h36m.H36MFileError as err:
        missing.append({"action": a, "reason": str(err)})
        continue
      w = np.stack([h36m.with_root_velocity(x) for x in w])
      li = dataset.label_names.index(a)
      if dataset.label_one_hot:
        w = append_one_hot(w, li, len(dataset.label_names))
      wins.append(w)
      labs.append(np.full(len(w), li, np.int32))
      units.append(li * 2 + sub - 1)
    if not wins:
      raise ValueError(f"srnn protocol: no action of {list(dataset.label_names)} has both test "
                       f"files under {d.root}: {missing}")
    out.append(WindowSet(f"{prefix}{int(num)}", np.concatenate(wins), np.concatenate(labs),
                         np.concatenate(units).astype(np.int64), dataset.label_names,
                         int(e.past), int(e.horizon), dataset.fps, bool(e.wrap_euler), missing,
                         metric=metric))
  return out
