"""Train and evaluate several methods under one protocol; one combined table and plot.

  python -m experiments.compare --config=configs/stylized_walk.py:cpu \
      --config.data.root=/path/to/bandai2-walk/data --workdir=DIR \
      --methods=stylepred,stylepred_wo_se,stylepred_fc_gauss,seq2seq,tprnn,zero_velocity

Each method trains in DIR/<method> (resuming by itself) with the same config
and step budget plus its own overrides (`stylepred_jax.methods`). Writes
DIR/compare.json, DIR/compare.md (paper Tables 2-4 layout: per label and
method, mean [95% CI] at each horizon) and, with matplotlib (`viz` extra),
DIR/compare.png (error vs horizon) and DIR/nsweep.png when the methods include
`stylepred_n2` ... `stylepred_n6` (paper Fig. 2).
"""
from absl import app, flags
from ml_collections import config_flags

from stylepred_jax.compare import compare, compare_markdown
from stylepred_jax.log_util import setup_logging

_CONFIG = config_flags.DEFINE_config_file("config", None, "ml-collections config file.",
                                          lock_config=False)
_WORKDIR = flags.DEFINE_string("workdir", None, "Root directory; one subfolder per method.")
_METHODS = flags.DEFINE_list("methods", ["stylepred", "zero_velocity"], "Methods to compare.")
flags.mark_flags_as_required(["config", "workdir"])


def main(argv):
  if len(argv) > 1:
    raise app.UsageError(f"unexpected arguments: {argv[1:]}")
  setup_logging()
  out = compare(_CONFIG.value, _WORKDIR.value, list(_METHODS.value))
  print(compare_markdown(out))


if __name__ == "__main__":
  app.run(main)
