"""Train and evaluate several methods under one protocol: one table, paired CIs, plots.

  stylepred-compare --config=configs/stylized_walk.py:cpu \
      --config.data.root=/path/to/bandai2-walk/data --workdir=DIR \
      --methods=stylepred,stylepred_wo_se,stylepred_fc_gauss,seq2seq_sup,tprnn,zero_velocity \
      --budget_frames=3840000

Each method trains in DIR/<method> (resuming by itself) with the config plus
its preset (`stylepred_jax.presets`). `--budget_frames` gives every trained
method the same number of predicted training frames (batch x K x steps).
Writes DIR/compare.{json,md,csv} (per label and method, mean [95% cluster CI];
paired differences A - B on the same windows) and, with matplotlib,
DIR/compare.png and DIR/nsweep.png.
"""
from absl import flags

from stylepred_jax.cli._common import FLAGS, define_config, run_main
from stylepred_jax.compare import compare, compare_markdown, summarize_existing

_CONFIG = define_config(lock=False)
_METHODS = flags.DEFINE_list("methods", ["stylepred", "zero_velocity"], "Methods (presets) to compare.")
_BUDGET = flags.DEFINE_integer("budget_frames", 0, "Predicted training frames per trained method "
                               "(0: each preset's own train.num_steps).")
_PAIRS = flags.DEFINE_list("pairs", [], "Paired comparisons as A:B (default: every pair).")
_SUMMARIZE = flags.DEFINE_bool("summarize_only", False, "Train and score nothing: summarize the runs "
                                "already scored (a run without results is listed as missing).")
_SEEDS = flags.DEFINE_list("seeds", [], "Training seeds: each trained method is trained once per seed, "
                           "in DIR/<method>/seed<k> (default: --config.seed only).")


def _body():
  pairs = [tuple(p.split(":")) for p in _PAIRS.value] or None
  seeds = tuple(int(x) for x in _SEEDS.value) or None
  run = summarize_existing if _SUMMARIZE.value else compare
  out = run(_CONFIG.value, FLAGS.workdir, list(_METHODS.value), _BUDGET.value, pairs, seeds)
  print(compare_markdown(out))


def main() -> None:
  run_main(_body)


if __name__ == "__main__":
  main()
