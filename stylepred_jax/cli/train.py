"""Train (resuming from --workdir by itself), then evaluate (unless --noeval).

  stylepred-train --config=configs/synthetic.py --workdir=DIR [--config.a.b=v]
  stylepred-train ... --noeval      # train only; evaluate later with experiments.evaluate
  stylepred-train --config=configs/synthetic.py --print_config
  stylepred-train --multihost ...   # one process per host (docs/scaling.md)
"""
from absl import flags

from stylepred_jax.cli._common import FLAGS, define_config, run_main
from stylepred_jax import parallel
from stylepred_jax.errors import ConfigError
from stylepred_jax.models import is_trainable
from stylepred_jax.experiment import setup, train, train_and_evaluate

_CONFIG = define_config()
_MULTIHOST = flags.DEFINE_bool("multihost", False, "Call jax.distributed.initialize() first "
                               "(coordinator from the environment; docs/scaling.md).")
_EVAL = flags.DEFINE_bool("eval", True, "Evaluate on the test protocol after training.")


def _body():
  if _MULTIHOST.value:
    parallel.initialize_multihost()
  if _EVAL.value:
    train_and_evaluate(_CONFIG.value, FLAGS.workdir)
  elif not is_trainable(_CONFIG.value.model):
    raise ConfigError(f"config.model.name={_CONFIG.value.model.name!r} has nothing to train; "
                      f"drop --noeval to evaluate it")
  else:
    train(setup(_CONFIG.value, FLAGS.workdir), FLAGS.workdir)


def main() -> None:
  run_main(_body)


if __name__ == "__main__":
  main()
