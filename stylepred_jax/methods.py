"""Named methods for comparisons: each is a set of config overrides (models are configs).

`stylepred` is the paper; `stylepred_wo_se`, `stylepred_fc_gauss` and
`stylepred_n{2..6}` are its ablations (paper Tables 2-4, Figs. 2 and 4);
`seq2seq` and `tprnn` carry their papers' training schedules
(BASELINES.md: plain SGD, lr 0.005 / 0.01 x 0.95 every 10k steps, clip 5,
batch 16, 25 sampling-based output steps); the conditioning length of the
RNN baselines is the protocol's past (`eval.past`).
"""
from __future__ import annotations

from typing import Any

import ml_collections

_RNN_SCHEDULE = {
    "train.optimizer": "sgd", "train.lr_decay_per_epoch": 0.95, "train.steps_per_epoch": 10000,
    "train.grad_clip": 5.0, "train.batch_size": 16, "train.unroll": 25,
    "train.teacher_start": 0.0, "train.teacher_decay_per_epoch": 0.0,
    "train.backprop_through_feedback": True,
}

METHODS: dict[str, dict[str, Any]] = {
    "stylepred": {},
    "stylepred_wo_se": {"model.style_encoder": False},
    "stylepred_fc_gauss": {"model.encoder": "fc", "model.latent": "gaussian"},
    **{f"stylepred_n{n}": {"model.num_cond": n} for n in range(2, 7)},
    "seq2seq": {"model.name": "seq2seq", "model.num_cond": "eval.past",
                "train.learning_rate": 0.005, **_RNN_SCHEDULE},
    "seq2seq_sup": {"model.name": "seq2seq", "model.num_cond": "eval.past", "data.label_one_hot": True,
                    "train.learning_rate": 0.005, **_RNN_SCHEDULE},
    "tprnn": {"model.name": "tprnn", "model.num_cond": "eval.past",
              "train.learning_rate": 0.01, **_RNN_SCHEDULE},
    # Same architectures with Adam 1e-3: for short CPU budgets, where plain SGD
    # at 0.005 (a 100k-step schedule) has barely started to move.
    "seq2seq_adam": {"model.name": "seq2seq", "model.num_cond": "eval.past", **_RNN_SCHEDULE,
                     "train.optimizer": "adam", "train.learning_rate": 1e-3},
    "tprnn_adam": {"model.name": "tprnn", "model.num_cond": "eval.past", **_RNN_SCHEDULE,
                   "train.optimizer": "adam", "train.learning_rate": 1e-3},
    "zero_velocity": {"model.name": "zero_velocity"},
    "constant_velocity": {"model.name": "constant_velocity"},
}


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


def method_config(config: ml_collections.ConfigDict, name: str,
                  extra: dict[str, Any] | None = None) -> ml_collections.ConfigDict:
  """A copy of `config` with method `name`'s overrides (and `extra`) applied.

  A string value naming another key (e.g. "eval.past") copies that key's value.
  """
  if name not in METHODS:
    raise ValueError(f"--methods: unknown method {name!r}; expected some of {sorted(METHODS)}")
  c = ml_collections.ConfigDict(config.to_dict())
  for key, value in {**METHODS[name], **(extra or {})}.items():
    if isinstance(value, str) and "." in value and value.split(".")[0] in ("eval", "train", "model", "data"):
      value = _get(c, value)
    _set(c, key, value)
  return c
