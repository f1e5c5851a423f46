"""Named method presets for comparisons: each is a set of config overrides.

`stylepred` is the paper; `stylepred_wo_se`, `stylepred_fc_gauss` and
`stylepred_n{2..6}` are its ablations (paper Tables 2-4, Figs. 2 and 4).
The RNN baselines see what their papers feed them (docs/baselines.md): the
normalised joint-angle frame without the root-velocity columns the paper's
temporal encoder needs, the raw 0/1 action one-hot for Martinez's "residual
sup.", Martinez-style batches (a clip uniformly, then a start), MSE on their
own fed-back predictions, plain SGD with 0.95 decay 10 times over the run
(Martinez: every 10k of 100k steps), clipping 5, batch 16, and the
protocol's past as conditioning.
"""
from __future__ import annotations

from typing import Any

import ml_collections

_RNN = {
    "model.num_cond": "eval.past", "data.root_velocity": False, "train.sampler": "martinez",
    "train.loss": "mse", "train.optimizer": "sgd", "train.lr_decay_per_epoch": 0.95,
    "train.num_epochs": 10, "train.grad_clip": 5.0, "train.batch_size": 16,
    "train.unroll": "eval.horizon", "train.teacher_start": 0.0,
    "train.teacher_decay_per_epoch": 0.0, "train.backprop_through_feedback": True,
}
_ADAM = {"train.optimizer": "adam", "train.learning_rate": 1e-3}

PRESETS: dict[str, dict[str, Any]] = {
    "stylepred": {},
    "stylepred_wo_se": {"model.style_encoder": False},
    "stylepred_fc_gauss": {"model.encoder": "fc", "model.latent": "gaussian"},
    # Recipe ablation (docs/training.md): no gradient through the fed-back predictions.
    "stylepred_no_feedback_grad": {"train.backprop_through_feedback": False},
    **{f"stylepred_n{n}": {"model.num_cond": n} for n in range(2, 7)},
    "seq2seq_sup": {**_RNN, "model.name": "seq2seq", "data.label_one_hot": True,
                    "train.learning_rate": 0.005},
    "seq2seq_unsup": {**_RNN, "model.name": "seq2seq", "train.learning_rate": 0.005},
    "tprnn": {**_RNN, "model.name": "tprnn", "train.learning_rate": 0.01},
    # The same with Adam 1e-3: for short CPU budgets, where plain SGD at 0.005
    # (a 100k-step schedule) has barely started to move.
    "seq2seq_sup_adam": {**_RNN, "model.name": "seq2seq", "data.label_one_hot": True, **_ADAM},
    "seq2seq_unsup_adam": {**_RNN, "model.name": "seq2seq", **_ADAM},
    "tprnn_adam": {**_RNN, "model.name": "tprnn", **_ADAM},
    # siMLPe (H3.6M 3D protocol): the authors' release (needs --config.model.simlpe.weights=PATH),
    # and the same trained here as the authors do.
    "simlpe_released": {"model.name": "simlpe"},
    # Trained here as the authors do (their Adam, lr drop, L2, batch 256, 10-frame targets,
    # time-reversal augmentation, 50 conditioning frames).
    "simlpe": {"model.name": "simlpe", "model.num_cond": 50, "train.unroll": 10,
               "train.optimizer": "adam", "train.learning_rate": 3e-4, "train.lr_decay_per_epoch": 1.0,
               "train.lr_drop_at": 0.75, "train.lr_drop_to": 1e-5, "train.weight_decay": 1e-4,
               "train.batch_size": 256, "train.augment_reverse": True, "train.grad_clip": 0.0,
               "train.loss": "auto", "model.simlpe.weights": ""},
    "zero_velocity": {"model.name": "zero_velocity"},
    "constant_velocity": {"model.name": "constant_velocity"},
}

# Names as the papers' tables print them.
DISPLAY = {"stylepred": "Zhong et al. (stylepred)", "stylepred_wo_se": "w/o SE",
           "stylepred_fc_gauss": "FC + Gaussian",
           "stylepred_no_feedback_grad": "stylepred, no gradient through feedback", "seq2seq_sup": "Seq2seq (residual sup., label one-hot: privileged)",
           "seq2seq_unsup": "Seq2seq (residual unsup.)", "tprnn": "TP-RNN",
           "seq2seq_sup_adam": "Seq2seq (residual sup., Adam; label one-hot: privileged)",
           "seq2seq_unsup_adam": "Seq2seq (residual unsup., Adam)", "tprnn_adam": "TP-RNN (Adam)",
           "simlpe": "siMLPe (trained here)", "simlpe_released": "siMLPe (authors' weights)",
           "zero_velocity": "zero-velocity", "constant_velocity": "constant-velocity",
           **{f"stylepred_n{n}": f"stylepred N={n}" for n in range(2, 7)}}


def check_presets(names, config=None) -> None:
  bad = [n for n in names if n not in PRESETS]
  if bad:
    raise ValueError(f"--methods: unknown method(s) {bad}; expected some of {sorted(PRESETS)}")
  if config is not None and "simlpe_released" in names and not config.model.simlpe.weights:
    raise ValueError("--methods=simlpe_released needs --config.model.simlpe.weights=PATH (the "
                     "authors' .npz); 'simlpe' trains it here instead")


def _get(c, key):
  for k in key.split("."):
    c = c[k]
  return c


def _set(c, key, value):
  *path, last = key.split(".")
  for k in path:
    c = c[k]
  if last not in c:
    raise KeyError(f"method override names config.{key}, which does not exist")
  c[last] = value


def preset_config(config: ml_collections.ConfigDict, name: str,
                  extra: dict[str, Any] | None = None) -> ml_collections.ConfigDict:
  """A copy of `config` with preset `name`'s overrides (and `extra`) applied.

  A string value naming another key (e.g. "eval.past") copies that key's value.
  """
  check_presets([name])
  c = ml_collections.ConfigDict(config.to_dict())
  for key, value in {**PRESETS[name], **(extra or {})}.items():
    if isinstance(value, str) and "." in value and value.split(".")[0] in ("eval", "train", "model", "data"):
      value = _get(c, value)
    _set(c, key, value)
  return c
