"""Built-in synthetic stylized walking: the default, CPU-sized main job.

Launch (train, checkpoint, evaluate; results in DIR/eval/results.{json,md}):

  python -m experiments.train --config=configs/synthetic.py --workdir=/tmp/stylepred_synth

Seconds-long variant for tests and CI:

  python -m experiments.train --config=configs/synthetic.py:smoke --workdir=/tmp/smoke

Re-evaluate the latest checkpoint:

  python -m experiments.evaluate --config=configs/synthetic.py --workdir=/tmp/stylepred_synth
"""
from configs.base import get_base_config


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

  # CPU-sized model (the paper's is lstm_hidden=1024; see configs/base.py).
  c.model.lstm_hidden = 256
  c.model.rnn_hidden = 256        # seq2seq / TP-RNN baselines, CPU-sized
  c.train.batch_size = 32
  c.train.unroll = 5               # K; cost is linear in K (10 halves the steps/s)
  c.train.num_steps = 2000
  c.train.steps_per_epoch = 100   # "epoch" for the lr / teacher-forcing schedules
  c.train.grad_clip = 1.0
  c.train.log_every = 100
  c.train.checkpoint_every = 500

  if arg == "smoke":
    c.data.clips_per_style = 3
    c.data.min_frames = 60
    c.data.max_frames = 80
    c.model.lstm_hidden = 16
    c.model.rnn_hidden = 16
    c.model.pred_hidden = (16, 16)
    c.model.recon_hidden = (16, 16)
    c.model.latent_dim = 8
    c.model.num_components = 2
    c.train.batch_size = 8
    c.train.unroll = 3
    c.train.num_steps = 6
    c.train.steps_per_epoch = 2
    c.train.log_every = 2
    c.train.checkpoint_every = 3
    c.eval.windows_per_label = 4
  elif arg:
    raise ValueError(f"configs/synthetic.py: unknown config argument {arg!r}; expected 'smoke' or nothing")
  return c
