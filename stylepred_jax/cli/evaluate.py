"""Evaluate the selected checkpoint in --workdir (or a parameter-free baseline).

  stylepred-evaluate --config=configs/synthetic.py --workdir=DIR

The normaliser comes from the workdir's checkpoint; the config must match the
workdir's `config.json` (eval.* may differ).
"""
from stylepred_jax.cli._common import FLAGS, define_config, run_main
from stylepred_jax.experiment import evaluate, report_markdown, setup

_CONFIG = define_config()


def _body():
  res = evaluate(setup(_CONFIG.value, FLAGS.workdir), FLAGS.workdir)
  print(report_markdown(res))


def main() -> None:
  run_main(_body)


if __name__ == "__main__":
  main()
