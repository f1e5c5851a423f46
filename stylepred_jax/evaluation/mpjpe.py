"""`mpjpe`: 3D joint error on Human3.6M, the protocol of Mao et al. 2020 and Guo et al. 2023.

Windows (docs/protocols.md "mpjpe"): per action of test subject S5, 256 windows of
50 + 25 frames at 25 Hz, drawn as in HisRepItself's `find_indices_256`: one
`RandomState(1234567890)`, 128 draws, each a start in [16, n1 - 150) on subaction 1
and then one in [16, n2 - 150) on subaction 2. These are exactly the draws of the
`srnn` protocol with 256 windows, so with `eval.srnn_windows` containing 256 the
Euler set `srnn256` and the 3D set `mpjpe256` score the same windows.

Metric: joint positions from `data.h36m.joint_positions_mm` (root zeroed). A
method predicts the 22 moving joints (`PREDICTED`); they are placed into the
ground truth's 32-joint skeleton, the six duplicate joints (`DUPLICATES`) copy
their twins (`TWINS`), and MPJPE is the mean Euclidean distance over all 32 joints
in mm (`metrics.mpjpe`). The independent unit is the (action, subaction) sequence, as in `srnn`.
"""
from __future__ import annotations

from stylepred_jax.data import h36m
from stylepred_jax.data.pipeline import MotionDataset
from stylepred_jax.evaluation.registry import register_protocol
from stylepred_jax.evaluation.common import WindowSet

NUM_WINDOWS = 256


def start_indices(len1: int, len2: int, num: int = NUM_WINDOWS) -> list[tuple[int, int]]:
  """(subaction, start) of the 3D protocol's windows on two 25 Hz sequences of these lengths."""
  return h36m.srnn_start_indices(len1, len2, num)


@register_protocol("mpjpe")
def windows(dataset: MotionDataset, config, split: str = "test") -> list[WindowSet]:
  """The `srnn` Euler sets of `eval.srnn_windows` (if any), then `mpjpe256` (mm)."""
  from stylepred_jax.evaluation import srnn
  e = config.eval
  args = (int(e.past), int(e.horizon), int(config.data.srnn_subject), bool(e.wrap_euler), split)
  return (srnn.window_sets(dataset, tuple(e.srnn_windows), *args)
          + srnn.window_sets(dataset, (NUM_WINDOWS,), *args, prefix="mpjpe", metric="mpjpe"))
