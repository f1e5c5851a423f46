"""Several futures per test window from the GMM latent: accuracy, diversity, NPSS, a fan plot.

  stylepred-sample --config=configs/synthetic.py --workdir=DIR \
      [--num_samples=10] [--windows_per_label=4] [--weight_temperature=1] [--sigma_temperature=1]

Writes DIR/samples/samples.npz (raw futures, (S, B, T, D)), samples.json
(best-of-S and mean-of-S Euler error at each horizon with 95 % t-intervals over
clips, APD diversity in Euler radians, NPSS of the samples, and the
same for the deterministic mixture-mean prediction) and, with matplotlib,
fan.png (the futures of one joint angle). docs/sampling.md says what the
numbers mean and what the deterministic prediction trades against samples.
"""
import os

import jax
from absl import flags, logging

from stylepred_jax.cli._common import FLAGS, define_config, run_main
from stylepred_jax import sample
from stylepred_jax.evaluation.labelled import window_set as labelled_window_set
from stylepred_jax.experiment import setup
from stylepred_jax.predictor import load

_CONFIG = define_config()
_N = flags.DEFINE_integer("num_samples", 10, "Futures per window.")
_W = flags.DEFINE_integer("windows_per_label", 4, "Test windows per label.")
_TW = flags.DEFINE_float("weight_temperature", 1.0, "Temperature on the GMM weights.")
_TS = flags.DEFINE_float("sigma_temperature", 1.0, "Factor on the GMM sigma.")
_SEED = flags.DEFINE_integer("seed", 0, "Sampling seed.")


def _body():
  c, wd = _CONFIG.value, FLAGS.workdir
  p, exp, e = load(wd), setup(c, wd), c.eval
  ws = labelled_window_set(exp.dataset, "test", _W.value, int(e.past), int(e.horizon), int(e.seed),
                           bool(e.wrap_euler))
  res, arrays = sample.sample_report(p, ws, _N.value, jax.random.PRNGKey(_SEED.value), _TW.value,
                                     _TS.value, int(e.seed))
  paths = sample.write_samples(os.path.join(wd, "samples"), p, ws, res, arrays)
  logging.info("wrote %s", ", ".join(paths))
  print(sample.samples_table(res))


def main() -> None:
  run_main(_body)


if __name__ == "__main__":
  main()
