"""Train (resuming from --workdir by itself), then evaluate.

  python -m experiments.train --config=configs/synthetic.py --workdir=DIR [--config.a.b=v]
  python -m experiments.train --config=configs/synthetic.py --print_config
"""
from experiments._common import FLAGS, define_config, run_main
from stylepred_jax.experiment import train_and_evaluate

_CONFIG = define_config()

if __name__ == "__main__":
  run_main(lambda: train_and_evaluate(_CONFIG.value, FLAGS.workdir))
