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

from stylepred_jax.export import export
from stylepred_jax.log_util import setup_logging

_CONFIG = config_flags.DEFINE_config_file("config", None, "ml-collections config file.",
                                          lock_config=True)
_WORKDIR = flags.DEFINE_string("workdir", None, "Directory with checkpoints.")
_OUT = flags.DEFINE_string("out", None, "Output folder (default WORKDIR/export).")
_PER_STYLE = flags.DEFINE_integer("per_style", 1, "Windows exported per style.")
flags.mark_flags_as_required(["config", "workdir"])


def main(argv):
  if len(argv) > 1:
    raise app.UsageError(f"unexpected arguments: {argv[1:]}")
  setup_logging()
  out = _OUT.value or os.path.join(_WORKDIR.value, "export")
  paths = export(_CONFIG.value, _WORKDIR.value, out, _PER_STYLE.value)
  logging.info("wrote %d BVH files to %s", len(paths), out)


if __name__ == "__main__":
  app.run(main)
