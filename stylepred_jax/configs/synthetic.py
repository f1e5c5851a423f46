"""Built-in synthetic stylized walking: the default, CPU-sized main job.

Launch (train, checkpoint, evaluate; results in DIR/eval/results.{json,md}):

  python -m experiments.train --config=configs/synthetic.py --workdir=/tmp/stylepred_synth

Seconds-long variant for tests and CI:

  python -m experiments.train --config=configs/synthetic.py:smoke --workdir=/tmp/smoke

Re-evaluate the latest checkpoint:

  python -m experiments.evaluate --config=configs/synthetic.py --workdir=/tmp/stylepred_synth
"""
from stylepred_jax.configs.base import get_base_config, shrink_to_cpu, shrink_to_smoke


UNROLL = 5


def get_config(arg: str | None = None):
  c = get_base_config()
  c.data.name = "synthetic"
  c.data.seed = 0
  c.data.clips_per_style = 14     # 7 styles -> 70 / 14 / 14 train / val / test clips
  c.data.min_frames = 200
  c.data.max_frames = 300
  c.data.fps = 25.0
  c.data.split_seed = 0
  c.data.styles = ()              # () = all built-in styles

  # CPU-sized model (the paper's is lstm_hidden=1024; see configs/base.py): LSTM 256,
  # clipping 1. K = UNROLL = 5, a named deviation (docs/training.md: the paper unrolls
  # the scored horizon, 25 here). Measured on this job (docs/performance.md): K = 5
  # trains in 2.5 min and scored better at every horizon than K = 10 (4.2 min).
  shrink_to_cpu(c)
  c.train.batch_size = 32
  c.train.unroll = UNROLL
  c.train.num_steps = 2000        # 150 epochs of 13.3 steps: P = 0 from step 534 on
  c.train.log_every = 100
  c.train.checkpoint_every = 500
  c.eval.windows_per_label = (64,)

  if arg == "smoke":
    shrink_to_smoke(c)
    c.data.clips_per_style = 3
    c.data.min_frames = 60
    c.data.max_frames = 80
    c.model.latent_dim = 8
    c.model.num_components = 2
    c.train.unroll = 3
    c.train.num_steps = 6
    c.train.checkpoint_every = 3
    c.eval.windows_per_label = (4,)
  elif arg:
    raise ValueError(f"configs/synthetic.py: unknown config argument {arg!r}; expected 'smoke' or nothing")
  return c
