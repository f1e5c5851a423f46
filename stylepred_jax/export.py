"""Export predicted and ground-truth test windows as BVH files (library side of experiments.export_bvh)."""
from __future__ import annotations

import os

import numpy as np

from stylepred_jax.data import bvh
from stylepred_jax.data.pipeline import sample_windows
from stylepred_jax.rollout import make_predict_fn
from stylepred_jax.experiment import restore_params, setup


def export(config, workdir: str, out: str, per_style: int) -> list[str]:
  exp = setup(config, workdir)
  to_motion = exp.dataset.to_motion
  if to_motion is None:
    raise ValueError(f"config.data.name={config.data.name!r}: this dataset has no kinematic tree "
                     f"(MotionDataset.to_motion), so it cannot be exported as BVH")
  params, _ = restore_params(exp, workdir)
  predict = make_predict_fn(exp.model)
  past, horizon = int(config.eval.past), int(config.eval.horizon)
  wins, labs = sample_windows(exp.dataset.clips["test"], exp.dataset.labels["test"], past + horizon,
                              per_style, int(config.eval.seed))
  x = exp.norm.normalize(wins)
  pred = exp.norm.denormalize(np.asarray(predict(params, x[:, :past], horizon)))
  os.makedirs(out, exist_ok=True)
  paths = []
  for i, lab in enumerate(labs):
    style = exp.dataset.label_names[lab]
    for kind, fut in (("pred", pred[i]), ("gt", wins[i, past:])):
      frames = np.concatenate([wins[i, :past], fut], 0)
      motion = to_motion(frames)
      p = os.path.join(out, f"{style}_{i:03d}_{kind}.bvh")
      bvh.write(motion, p)
      paths.append(p)
  return paths
