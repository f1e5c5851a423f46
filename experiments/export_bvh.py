"""Write predicted and ground-truth test clips as BVH files (open them in Blender).

  python -m experiments.export_bvh --config=configs/stylized_walk.py --workdir=DIR \
      [--per_style=1] [--out=DIR/export]

For each style, `per_style` seeded test windows: the past frames followed by
the model's rollout (`*_pred.bvh`) and by the ground truth (`*_gt.bvh`), on
the dataset's own skeleton at the dataset rate.
"""
import os

from absl import app, flags, logging
from ml_collections import config_flags
import numpy as np

from stylepred_jax.data.pipeline import sample_windows
from stylepred_jax.data import bvh, stylized
from stylepred_jax.log_util import setup_logging
from stylepred_jax.rollout import make_predict_fn
from stylepred_jax.trainer import restore_params, setup

_CONFIG = config_flags.DEFINE_config_file("config", None, "ml-collections config file.",
                                          lock_config=True)
_WORKDIR = flags.DEFINE_string("workdir", None, "Directory with checkpoints.")
_OUT = flags.DEFINE_string("out", None, "Output folder (default WORKDIR/export).")
_PER_STYLE = flags.DEFINE_integer("per_style", 1, "Windows exported per style.")
flags.mark_flags_as_required(["config", "workdir"])


def export(config, workdir: str, out: str, per_style: int) -> list[str]:
  exp = setup(config)
  skeleton = exp.dataset.skeleton
  if skeleton is None:
    raise ValueError(f"config.data.name={config.data.name!r}: export needs a BVH dataset (stylized)")
  params = restore_params(exp, workdir)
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
      motion = stylized.from_frames(frames, exp.dataset.layout, skeleton, fps=exp.dataset.fps)
      p = os.path.join(out, f"{style}_{i:03d}_{kind}.bvh")
      bvh.write(motion, p)
      paths.append(p)
  return paths


def main(argv):
  if len(argv) > 1:
    raise app.UsageError(f"unexpected arguments: {argv[1:]}")
  setup_logging()
  out = _OUT.value or os.path.join(_WORKDIR.value, "export")
  paths = export(_CONFIG.value, _WORKDIR.value, out, _PER_STYLE.value)
  logging.info("wrote %d BVH files to %s", len(paths), out)


if __name__ == "__main__":
  app.run(main)
