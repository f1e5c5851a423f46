"""Fail at start, naming the config key, instead of deep inside a jitted function."""
from __future__ import annotations

from stylepred_jax.data import known_datasets
from stylepred_jax.errors import ConfigError
from stylepred_jax.evaluation import known_protocols
from stylepred_jax.models import known_models


def _need(cond: bool, key: str, msg: str):
  if not cond:
    raise ConfigError(f"config.{key}: {msg}")


def validate(config) -> None:
  """Check the keys every experiment relies on; raise ConfigError naming the first bad one."""
  _need(config.data.name in known_datasets(), "data.name",
        f"{config.data.name!r} is not a known dataset; expected one of {list(known_datasets())}")
  _need(config.model.name in known_models(), "model.name",
        f"{config.model.name!r} is not a known model; expected one of {list(known_models())}")
  _need(config.eval.protocol in known_protocols(), "eval.protocol",
        f"{config.eval.protocol!r} is not a known protocol; expected one of {list(known_protocols())}")
  _need(int(config.model.num_cond) >= 2, "model.num_cond",
        f"N must be >= 2 (the temporal encoder splits the window into two "
        f"interleaved sequences), got {config.model.num_cond}")
  _need(int(config.eval.horizon) >= 1, "eval.horizon",
        f"must be >= 1 frame, got {config.eval.horizon}")
  _need(int(config.eval.past) >= int(config.model.num_cond), "eval.past",
        f"must be >= model.num_cond={config.model.num_cond}, got {config.eval.past}")
  _need(int(config.train.unroll) >= 1, "train.unroll", f"K must be >= 1, got {config.train.unroll}")
  _need(int(config.train.batch_size) >= 1, "train.batch_size",
        f"must be >= 1, got {config.train.batch_size}")
  _need(float(config.train.learning_rate) > 0, "train.learning_rate", "must be > 0")
  _need(int(config.train.num_steps) > 0 or int(config.train.num_epochs) > 0, "train.num_steps",
        "set train.num_steps or train.num_epochs > 0")
  t = config.train
  _need(not (int(t.num_steps) > 0 and int(t.steps_per_epoch) > 0), "train.steps_per_epoch",
        f"set either train.num_steps ({t.num_steps}: the run's length; an epoch is "
        f"num_steps / num_epochs) or train.steps_per_epoch ({t.steps_per_epoch}), not both")
  _need(t.loss in ("auto", "paper", "mse", "joint_position"), "train.loss",
        f"{t.loss!r}; expected auto, paper, mse or joint_position")
  _need(0.0 <= float(t.lr_drop_at) < 1.0, "train.lr_drop_at", f"must be in [0, 1), got {t.lr_drop_at}")
  _need(float(t.lr_drop_to) > 0, "train.lr_drop_to", f"must be > 0, got {t.lr_drop_to}")
  _need(float(t.weight_decay) >= 0, "train.weight_decay", f"must be >= 0, got {t.weight_decay}")
  _need(t.sampler in ("windows", "martinez"), "train.sampler",
        f"{t.sampler!r}; expected windows or martinez")
  _need(t.on_nonfinite in ("stop", "skip"), "train.on_nonfinite",
        f"{t.on_nonfinite!r}; expected stop or skip")
  _need(t.select in ("last", "val"), "train.select", f"{t.select!r}; expected last or val")
  _need(t.select != "val" or int(t.val_every) > 0, "train.val_every",
        "train.select='val' needs train.val_every > 0")
  for k in ("kl", "pre", "recon", "smooth"):
    _need(k in config.train.loss_weights, f"train.loss_weights.{k}", "missing loss weight")
