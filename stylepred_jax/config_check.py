"""Fail at start, naming the config key, instead of deep inside a jitted function."""
from __future__ import annotations

from stylepred_jax.data import known_datasets
from stylepred_jax.errors import ConfigError
from stylepred_jax.evaluation import known_protocols
from stylepred_jax.losses import LOSS_TERMS
from stylepred_jax.checkpoint import SELECT, tracks_best
from stylepred_jax.models import known_models


def _need(cond: bool, key: str, msg: str):
  if not cond:
    raise ConfigError(f"config.{key}: {msg}")


INF = float("inf")


class Range:
  """An allowed interval for a numeric key (`[lo, hi]`, either end open); tuples check each entry."""

  def __init__(self, lo: float, hi: float = INF, integer: bool = True, open_lo: bool = False,
               open_hi: bool = False):
    self.lo, self.hi, self.integer, self.open_lo, self.open_hi = lo, hi, integer, open_lo, open_hi

  def __str__(self) -> str:
    kind = "an integer" if self.integer else "a number"
    hi = "inf" if self.hi == INF else f"{self.hi:g}"
    return (f"{kind} in {'(' if self.open_lo else '['}{self.lo:g}, {hi}"
            f"{')' if self.open_hi or self.hi == INF else ']'}")

  def ok(self, v) -> bool:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
      return False
    if self.integer and not float(v).is_integer():
      return False
    above = v > self.lo if self.open_lo else v >= self.lo
    below = v < self.hi if self.open_hi else v <= self.hi
    return above and below


_N0, _N1, _N2 = Range(0), Range(1), Range(2)
_POS = Range(0.0, integer=False, open_lo=True)
_NONNEG = Range(0.0, integer=False)
_UNIT = Range(0.0, 1.0, integer=False)

# Every numeric key of every shipped config, with its range (tests/test_config_ranges.py walks them).
RANGES: dict[str, Range] = {
    "seed": _N0, "data.seed": _N0, "data.split_seed": _N0, "eval.seed": _N0, "mesh.data": _N0,
    "data.clips_per_style": _N1, "data.min_frames": _N1, "data.max_frames": _N1,
    "data.srnn_subject": _N1, "data.train_subjects": _N1, "data.val_subjects": _N1,
    "data.test_subjects": _N1, "data.fps": _POS, "data.min_std": _NONNEG,
    "eval.batch_size": _N1, "eval.horizon": _N1, "eval.past": _N1, "eval.srnn_windows": _N1,
    "eval.windows_per_label": _N1,
    "model.num_cond": _N2, "model.fc_hidden": _N1, "model.latent_dim": _N1, "model.lstm_hidden": _N1,
    "model.num_components": _N1, "model.num_heads": _N1, "model.qkv_dim": _N1,
    "model.pred_hidden": _N1, "model.recon_hidden": _N1, "model.temporal_dim": _N1,
    "model.token_dim": _N1, "model.pred_init_scale": _POS, "model.sigma": _POS,
    "model.seq2seq.hidden": _N1, "model.tprnn.hidden": _N1, "model.tprnn.alpha": _UNIT,
    "model.simlpe.chunk": _N1, "model.simlpe.dim": _N1, "model.simlpe.num_layers": _N1,
    "model.simlpe.seq_len": _N2,
    "train.batch_size": _N1, "train.checkpoint_every": _N1, "train.log_every": _N1,
    "train.max_to_keep": _N1, "train.num_epochs": _N1, "train.num_steps": _N0,
    "train.steps_per_epoch": _N0, "train.stop_after": _N0, "train.unroll": _N1,
    "train.val_every": _N0, "train.val_windows": _N1,
    "train.grad_clip": _NONNEG, "train.learning_rate": _POS,
    **{f"train.loss_weights.{k}": _NONNEG for k in LOSS_TERMS},
    "train.lr_decay_per_epoch": Range(0.0, 1.0, integer=False, open_lo=True),
    "train.lr_drop_at": Range(0.0, 1.0, integer=False, open_hi=True), "train.lr_drop_to": _POS,
    "train.teacher_decay_per_epoch": _NONNEG, "train.teacher_floor": _UNIT,
    "train.teacher_start": _UNIT, "train.weight_decay": _NONNEG,
}


def check_ranges(config) -> None:
  """Every key of `RANGES` present in `config` holds a value (or tuple of values) in range."""
  from stylepred_jax.workdir import flatten
  flat = flatten(config.to_dict())
  for key, rng in RANGES.items():
    if key not in flat or flat[key] is None:
      continue
    v = flat[key]
    vals = list(v) if isinstance(v, (tuple, list)) else [v]
    bad = [x for x in vals if not rng.ok(x)]
    if bad:
      each = " for each entry" if isinstance(v, (tuple, list)) else ""
      raise ConfigError(f"config.{key}={v!r}: expected {rng}{each}")


def validate(config) -> None:
  """Check the keys every experiment relies on; raise ConfigError naming the first bad one."""
  check_ranges(config)
  _need(config.data.name in known_datasets(), "data.name",
        f"{config.data.name!r} is not a known dataset; expected one of {list(known_datasets())}")
  _need(config.model.name in known_models(), "model.name",
        f"{config.model.name!r} is not a known model; expected one of {list(known_models())}. To "
        f"add one, register it with @register_model in a module and pass "
        f"--config.imports=\"('your_module',)\" (docs/extending.md)")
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
  if "on_bad_file" in config.data:
    _need(config.data.on_bad_file in ("error", "skip"), "data.on_bad_file",
          f"{config.data.on_bad_file!r}; expected error or skip")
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
  _need(t.select in SELECT, "train.select", f"{t.select!r}; expected one of {list(SELECT)}")
  _need(not tracks_best(t.select) or int(t.val_every) > 0, "train.val_every",
        "train.select='val' needs train.val_every > 0")
  for k in LOSS_TERMS:
    _need(k in config.train.loss_weights, f"train.loss_weights.{k}", "missing loss weight")
