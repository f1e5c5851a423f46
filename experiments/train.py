"""Train (resuming from --workdir by itself), then evaluate.

  python -m experiments.train --config=configs/synthetic.py --workdir=DIR [--config.a.b=v]
"""
from absl import app, flags
from ml_collections import config_flags

from stylepred_jax.log_util import setup_logging

from stylepred_jax.trainer import train_and_evaluate

_CONFIG = config_flags.DEFINE_config_file("config", None, "ml-collections config file.",
                                          lock_config=True)
_WORKDIR = flags.DEFINE_string("workdir", None, "Directory for checkpoints and results.")
flags.mark_flags_as_required(["config", "workdir"])


def main(argv):
  if len(argv) > 1:
    raise app.UsageError(f"unexpected arguments: {argv[1:]}")
  setup_logging()
  train_and_evaluate(_CONFIG.value, _WORKDIR.value)


if __name__ == "__main__":
  app.run(main)
