"""`stylepred_jax.load(workdir)`: a trained model as a plain predictor, from the workdir alone.

The checkpoint's metadata holds the resolved config, the normaliser and the
layouts (docs/workdir.md), so no dataset is needed:

  p = stylepred_jax.load("/tmp/run")
  future = p.predict(frames, horizon=25)     # raw (B, T, D) in, raw (B, 25, D) out
  p.model, p.params, p.num_cond, p.layout    # for your own jax.jit / vmap code
"""
from __future__ import annotations

import dataclasses
from typing import Any

import flax.linen as nn
import jax.numpy as jnp
import ml_collections
import numpy as np

from stylepred_jax.checkpoint import Checkpointer, restore_selected_params
from stylepred_jax.data.pipeline import Normalizer
from stylepred_jax.layout import FrameLayout
from stylepred_jax.models import build_model, example_input, param_shapes
from stylepred_jax.plugins import load_imports
from stylepred_jax.workdir import with_defaults
from stylepred_jax.rollout import make_predict_fn


@dataclasses.dataclass
class Predictor:
  """A trained model with its normaliser.

  `layout` is the layout of the raw frames `predict` takes and returns (the
  dataset's full frame); `model_layout` the normalised, reduced frame the
  model itself sees (`model.apply` / `rollout` work in that space).
  """
  model: nn.Module
  params: Any
  norm: Normalizer
  layout: FrameLayout
  model_layout: FrameLayout
  config: ml_collections.ConfigDict
  step: int
  label_names: tuple[str, ...] = ()

  def __post_init__(self):
    self._predict = make_predict_fn(self.model)

  @property
  def num_cond(self) -> int:
    return int(self.model.num_cond)

  def predict(self, frames_raw: np.ndarray, horizon: int) -> np.ndarray:
    """(B, T, D) raw frames, T >= num_cond -> (B, horizon, D) raw predicted frames."""
    x = np.asarray(frames_raw, np.float32)
    if x.ndim != 3 or x.shape[-1] != self.layout.dim or x.shape[1] < self.num_cond:
      raise ValueError(f"predict: expected frames of shape (B, T >= {self.num_cond}, "
                       f"{self.layout.dim}) in the layout of Predictor.layout, got {x.shape}")
    if not np.isfinite(x).all():
      raise ValueError("predict: the frames contain non-finite values")
    pred = self._predict(self.params, jnp.asarray(self.norm.normalize(x)), int(horizon))
    return np.asarray(self.norm.denormalize(np.asarray(pred)))


def load(workdir: str, which: str = "selected") -> Predictor:
  """The predictor of a workdir: the checkpoint its evaluation scores (`which="selected"`:
  the best val checkpoint when `train.select = "val"`, else the latest), or `"latest"`.
  Only the params are read (no optimiser state, no optimiser to build)."""
  ck = Checkpointer(workdir)
  try:
    if ck.latest_step() is None:
      raise FileNotFoundError(f"no checkpoint under {ck.directory}")
    meta = ck.read_meta()
  finally:
    ck.close()
  if "normalizer" not in meta:
    raise ValueError(f"{ck.directory}: checkpoint metadata has no normaliser (written by an "
                     f"older version); retrain, or evaluate with the dataset")
  config = with_defaults(meta["config"])
  load_imports(config)                       # a user model registered by a module of the run
  model_layout = FrameLayout.from_dict(meta["model_layout"])
  model = build_model(config.model, model_layout)
  params, info = restore_selected_params(workdir, config.train.select,
                                         param_shapes(model, example_input(model, model_layout)), which)
  return Predictor(model, params, Normalizer.from_state_dict(meta["normalizer"]),
                   FrameLayout.from_dict(meta["layout"]), model_layout, config, info["step"],
                   tuple(meta["dataset"]["label_names"]))
