"""Write predicted and ground-truth test clips as BVH files (open them in Blender).

  stylepred-export-bvh --config=configs/stylized_walk.py --workdir=DIR \
      [--per_style=1] [--out=DIR/export]

For each style (or action), `per_style` seeded test windows: the past frames
followed by the model's rollout (`*_pred.bvh`) and by the ground truth
(`*_gt.bvh`), on the dataset's kinematic tree at the dataset rate: the BVH
files' own skeleton, the Martinez tree for Human3.6M, the generator's tree
for synthetic data (docs/figures.md).
"""
import os

from absl import flags, logging

from stylepred_jax.cli._common import FLAGS, define_config, run_main
from stylepred_jax.export import export

_CONFIG = define_config()
_OUT = flags.DEFINE_string("out", None, "Output folder (default WORKDIR/export).")
_PER_STYLE = flags.DEFINE_integer("per_style", 1, "Windows exported per style.")


def _body():
  out = _OUT.value or os.path.join(FLAGS.workdir, "export")
  paths = export(_CONFIG.value, FLAGS.workdir, out, _PER_STYLE.value)
  logging.info("wrote %d BVH files to %s", len(paths), out)


def main() -> None:
  run_main(_body)


if __name__ == "__main__":
  main()
