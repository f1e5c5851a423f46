"""Shared defaults: the paper's model and training settings (sec. 4.2.3, SPEC s.2).

Not a launchable config by itself; `configs/synthetic.py` and the dataset
configs start from `get_base_config()` and override what differs.
"""
import ml_collections
from ml_collections import config_dict


def get_base_config() -> ml_collections.ConfigDict:
  c = ml_collections.ConfigDict()
  c.seed = 0

  c.data = ml_collections.ConfigDict()
  c.data.name = "synthetic"
  c.data.min_std = 1e-4           # dims with train std below this are dropped (SPEC s.3)
  c.data.label_one_hot = False    # append the action/style one-hot to every frame (Martinez "sup.")
  c.data.layout = ml_collections.ConfigDict()
  c.data.layout.dim = config_dict.placeholder(int)         # optional check against the data
  c.data.layout.num_joints = config_dict.placeholder(int)

  m = c.model = ml_collections.ConfigDict()
  m.name = "stylepred"            # stylepred | zero_velocity | constant_velocity
  m.num_cond = 5                  # N
  m.style_encoder = True          # False: the paper's "w/o SE" ablation
  m.encoder = "transformer"       # transformer | fc   (Fig. 4 ablation)
  m.latent = "gmm"                # gmm | gaussian     (Fig. 4 ablation)
  m.token_dim = 32                # D
  m.num_heads = 8                 # H
  m.qkv_dim = 32                  # Q = K = V, total over heads
  m.fc_hidden = (512, 512, 256)
  m.num_components = 8            # M
  m.latent_dim = 64               # |F_s|
  m.sigma = 0.5
  m.sampling = "mean"             # mean | component
  m.lstm_hidden = 1024
  m.temporal_dim = 32             # |F_t|
  m.pred_hidden = (256, 512)
  m.recon_hidden = (288, 512)
  m.pred_init_scale = 1e-2
  # RNN baselines (BASELINES.md): seq2seq GRU / TP-RNN LSTM width, TP-RNN LeakyReLU slope.
  m.rnn_hidden = 1024
  m.tprnn_alpha = 0.3

  t = c.train = ml_collections.ConfigDict()
  t.batch_size = 32
  t.unroll = 10                   # K scheduled-sampling steps per window
  t.num_epochs = 150
  t.num_steps = 0                 # > 0 overrides num_epochs
  t.steps_per_epoch = 0           # 0: one pass over all training windows
  t.learning_rate = 5e-3
  t.lr_decay_per_epoch = 0.98
  t.grad_clip = 0.0               # 0: off (the paper does not clip)
  t.optimizer = "adam"            # adam | sgd
  t.teacher_start = 1.0           # scheduled sampling P at epoch 0
  t.teacher_decay_per_epoch = 0.025
  t.teacher_floor = 0.0
  t.backprop_through_feedback = False
  t.loss_weights = ml_collections.ConfigDict(dict(kl=0.1, pre=1.0, recon=0.2, smooth=0.05))
  t.log_every = 100
  t.checkpoint_every = 1000
  t.max_to_keep = 3

  e = c.eval = ml_collections.ConfigDict()
  e.past = 10                     # conditioning frames given to every method
  e.horizon = 25                  # predicted frames (1000 ms at 25 Hz)
  e.windows_per_label = 64
  e.seed = 0
  e.batch_size = 512
  e.wrap_euler = False            # True: angle differences modulo 2 pi (BVH sets; not Martinez)
  return c


def shrink_to_cpu(c: ml_collections.ConfigDict) -> None:
  """The CPU-sized variant shared by the dataset configs: LSTM 256, K = 5, clipping 1."""
  c.model.lstm_hidden = 256
  c.model.rnn_hidden = 256
  c.train.unroll = 5
  c.train.grad_clip = 1.0


def shrink_to_smoke(c: ml_collections.ConfigDict) -> None:
  """The `smoke` variant: a tiny model and a few steps, so train + evaluate takes seconds."""
  c.model.lstm_hidden = 16
  c.model.rnn_hidden = 16
  c.model.pred_hidden = (16, 16)
  c.model.recon_hidden = (16, 16)
  c.train.batch_size = 8
  c.train.unroll = 2
  c.train.num_steps = 4
  c.train.steps_per_epoch = 2
  c.train.log_every = 2
  c.train.checkpoint_every = 2
