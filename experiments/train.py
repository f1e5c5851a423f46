"""Train (resuming from --workdir by itself), then evaluate.

  python -m experiments.train --config=configs/synthetic.py --workdir=DIR [--config.a.b=v]
  python -m experiments.train --config=configs/synthetic.py --print_config
  python -m experiments.train --multihost ...   # one process per host (docs/scaling.md)
"""
from absl import flags

from experiments._common import FLAGS, define_config, run_main
from stylepred_jax import parallel
from stylepred_jax.experiment import train_and_evaluate

_CONFIG = define_config()
_MULTIHOST = flags.DEFINE_bool("multihost", False, "Call jax.distributed.initialize() first "
                               "(coordinator from the environment; docs/scaling.md).")


def _body():
  if _MULTIHOST.value:
    parallel.initialize_multihost()
  train_and_evaluate(_CONFIG.value, FLAGS.workdir)


if __name__ == "__main__":
  run_main(_body)
