"""Human3.6M (Martinez exp-map format), action-agnostic over all 15 actions.

Paper model (N = 5, LSTM 1024, Adam 0.005 x 0.98 per epoch, batch 32, K = 25:
training unrolls the scored 1000 ms):

  python -m experiments.train --config=configs/h36m.py --config.data.root=/path/to/h3.6m/dataset --workdir=DIR

CPU-sized variant (LSTM 256, K = 25, 3000 steps):

  python -m experiments.train --config=configs/h36m.py:cpu --config.data.root=... --workdir=DIR

Zero-velocity under the SRNN protocol (reproduces the published row):

  python -m experiments.evaluate --config=configs/h36m.py --config.model.name=zero_velocity \
      --config.data.root=... --workdir=DIR

Evaluation (protocol `srnn`) writes DIR/eval/results.{json,md,csv} with the set
srnn8; add 256 windows per action with `--config.eval.srnn_windows="(8,256)"`.

Model selection: S11 is held out as the validation subject (as later H3.6M work
does; a departure from Martinez, who trains on S1, 6, 7, 8, 9, 11), and the
checkpoint with the lowest val error is scored (`train.select = "val"`). For
Martinez's training set: `--config.data.train_subjects="(1,6,7,8,9,11)"
--config.data.val_subjects="()" --config.train.select=last --config.train.val_every=0`.
"""
from stylepred_jax.configs.base import get_base_config, shrink_to_cpu, shrink_to_smoke


def get_config(arg: str | None = None):
  c = get_base_config()
  c.data.name = "h36m"
  c.data.root = ""
  c.data.train_subjects = (1, 6, 7, 8, 9)
  c.data.val_subjects = (11,)    # model selection only (docs/protocols.md "Selection")
  c.data.test_subjects = (5,)
  c.data.actions = ()            # () = all 15 (action-agnostic)
  c.data.cache_dir = ""          # "" = ~/.cache/stylepred_jax/h36m; "none" disables
  c.data.srnn_subject = 5        # the test subject of the srnn protocol

  c.eval.protocol = "srnn"
  c.eval.past = 50
  c.eval.horizon = 25
  c.eval.srnn_windows = (8,)
  c.eval.batch_size = 256

  # An "epoch" for the per-epoch lr decay and teacher-forcing schedule: 1000
  # steps of 32 random windows (a full pass over all ~300k windows would make
  # 150 epochs 1.4M steps; the paper does not define its epoch).
  c.train.unroll = 25            # the scored horizon (1000 ms)
  c.train.steps_per_epoch = 1000
  c.train.num_epochs = 150
  c.train.log_every = 100
  c.train.checkpoint_every = 1000
  c.train.select = "val"
  c.train.val_every = 1000

  if arg == "cpu":
    shrink_to_cpu(c)
    c.train.steps_per_epoch = 0
    c.train.num_steps = 3000
    c.train.val_every = 250
  elif arg == "smoke":
    shrink_to_smoke(c)
    c.data.actions = ("walking", "eating")
    c.train.val_every = 2
  elif arg:
    raise ValueError(f"configs/h36m.py: unknown config argument {arg!r}; expected 'cpu', 'smoke' or nothing")
  return c
