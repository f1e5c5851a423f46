"""Figures of predicted motion (paper Fig. 3) for one test window and up to 3 trained models.

  stylepred-plot --config=configs/stylized_walk.py:cpu --config.data.root=DATA \
      --workdir=DIR [--others=DIR2,DIR3] [--label=angry] [--index=0] [--set=labelled256]

Writes, under DIR/plots (or --out), for window `index` of label `label` in the
protocol's set `set` (default: its first set):
  {stem}.png   skeletons at 80/160/320/400/560/1000 ms, one row per model;
  {stem}.gif   the last `gif_past` past frames, then the predictions;
  {stem}.json  the plotted joint positions (dataset units) and bones, to re-plot.
Works for every dataset with a kinematic tree (synthetic, Human3.6M, BVH).
"""
import json
import os

import numpy as np
from absl import flags, logging

from stylepred_jax.cli._common import FLAGS, define_config, run_main
from stylepred_jax import io_util, plotting
from stylepred_jax.data.pipeline import append_one_hot, strip_one_hot
from stylepred_jax.errors import ConfigError
from stylepred_jax.evaluation import get_protocol
from stylepred_jax.experiment import setup
from stylepred_jax.predictor import load

_CONFIG = define_config()
_OTHERS = flags.DEFINE_list("others", [], "Up to two more workdirs, drawn below the first.")
_NAMES = flags.DEFINE_list("names", [], "Display names (default: the workdirs' folder names).")
_SET = flags.DEFINE_string("set", None, "Window set of the protocol (default: its first).")
_LABEL = flags.DEFINE_string("label", None, "Style or action (default: the first label).")
_INDEX = flags.DEFINE_integer("index", 0, "Which window of that label.")
_GIF_PAST = flags.DEFINE_integer("gif_past", 10, "Past frames shown before the GIF's future.")
_OUT = flags.DEFINE_string("out", None, "Output folder (default WORKDIR/plots).")


def _window(exp, config):
  sets = get_protocol(config.eval.protocol)(exp.dataset, config, "test")
  names = [s.name for s in sets]
  ws = sets[0] if _SET.value is None else next((s for s in sets if s.name == _SET.value), None)
  if ws is None:
    raise ConfigError(f"--set={_SET.value!r}: the protocol {config.eval.protocol!r} has sets {names}")
  label = _LABEL.value or ws.label_names[int(ws.labels[0])]
  if label not in ws.label_names:
    raise ConfigError(f"--label={label!r}: expected one of {list(ws.label_names)}")
  idx = np.flatnonzero(ws.labels == ws.label_names.index(label))
  if not 0 <= _INDEX.value < len(idx):
    raise ConfigError(f"--index={_INDEX.value}: set {ws.name} has {len(idx)} windows of {label!r}")
  return ws, label, int(idx[_INDEX.value])


def _data_keys(config) -> dict:
  """The data config as JSON values (tuples and lists alike), without the keys that change
  what a model sees but not the windows (the label one-hot, root velocity hidden from RNNs)."""
  d = json.loads(json.dumps(config.data.to_dict()))
  for k in ("label_one_hot", "root_velocity"):
    d.pop(k, None)
  return d


def _default_names(dirs, predictors) -> list[str]:
  """The models' names; the workdir's folder beside it only where two share a model."""
  models = [p.config.model.name for p in predictors]
  return [m if models.count(m) == 1 else f"{m} ({os.path.basename(os.path.normpath(d))})"
          for m, d in zip(models, dirs)]


def _body():
  config = _CONFIG.value
  dirs = [FLAGS.workdir] + list(_OTHERS.value)
  if len(dirs) > 3:
    raise ConfigError(f"--others: at most 2 more workdirs (3 models side by side), got {len(dirs) - 1}")
  loaded = [load(d) for d in dirs]
  names = list(_NAMES.value) or _default_names(dirs, loaded)
  if len(names) != len(dirs):
    raise ConfigError(f"--names: {len(names)} names for {len(dirs)} workdirs")
  exp = setup(config, FLAGS.workdir)
  ds = exp.dataset
  if ds.to_motion is None:
    raise ConfigError(f"config.data.name={config.data.name!r}: the dataset has no kinematic tree")
  ws, label, i = _window(exp, config)
  window = ws.windows[i:i + 1]
  base = strip_one_hot(window, ds)
  data_keys = _data_keys(config)
  preds = {}
  for name, d, p in zip(names, dirs, loaded):
    other = _data_keys(p.config)
    if other != data_keys:
      bad = sorted(k for k in set(other) | set(data_keys) if other.get(k) != data_keys.get(k))
      raise ConfigError(f"{d}: trained on other data (config.data.{', '.join(bad)} differ), "
                        f"so its windows are not this window")
    x = append_one_hot(base, int(ws.labels[i]), len(ws.label_names)) \
        if p.config.data.label_one_hot else base
    preds[name] = p.predict(x[:, :ws.past], ws.horizon)[0, :, :base.shape[-1]]
  out = _OUT.value or os.path.join(FLAGS.workdir, "plots")
  stem = os.path.join(out, f"{ws.name}_{label}_{_INDEX.value:03d}")
  rec = plotting.window_figures(stem, ds, ws, base, preds, f"{config.data.name} {ws.name}, {label} "
                                f"#{_INDEX.value}", _GIF_PAST.value)
  rec.update({"dataset": config.data.name, "label": label, "index": _INDEX.value,
              "workdirs": dict(zip(names, dirs))})
  io_util.atomic_write_json(stem + ".json", rec)
  logging.info("wrote %s.{png,gif,json}", stem)
  print(f"wrote {stem}.png, .gif, .json; Euler error (rad) at {rec['horizons_ms']} ms: "
        f"{rec['euler_error_rad']}")


def main() -> None:
  run_main(_body)


if __name__ == "__main__":
  main()
