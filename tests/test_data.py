import numpy as np
import pytest

from stylepred_jax.data import synthetic
from stylepred_jax.data.pipeline import Normalizer, WindowSampler, sample_windows, split_by_clip
from stylepred_jax.layout import ABSENT, FrameLayout, paper_layout


def test_synthetic_is_seeded_and_in_layout():
  a, la, names = synthetic.generate(seed=3, clips_per_style=2)
  b, lb, _ = synthetic.generate(seed=3, clips_per_style=2)
  c, _, _ = synthetic.generate(seed=4, clips_per_style=2)
  assert len(names) >= 5 and la == lb
  assert all(np.array_equal(x, y) for x, y in zip(a, b))
  assert not np.array_equal(a[0][:50], c[0][:50])
  lay = synthetic.layout()
  assert all(x.shape[1] == lay.dim == 6 + 3 * lay.num_joints and x.dtype == np.float32 for x in a)
  # Root velocity is the finite difference of root position at 25 Hz.
  x = a[0]
  np.testing.assert_allclose(x[1:, 3:6], (x[1:, 0:3] - x[:-1, 0:3]) * 25.0, atol=1e-4)


def test_synthetic_styles_differ_subtly_but_measurably():
  clips, labels, names = synthetic.generate(seed=0, clips_per_style=6)
  labels = np.asarray(labels)
  feats = np.stack([c[:, 6:].mean(0) for c in clips])  # mean posture per clip
  centroids = np.stack([feats[labels == l].mean(0) for l in range(len(names))])
  within = np.mean([np.linalg.norm(feats[i] - centroids[labels[i]]) for i in range(len(clips))])
  d = np.linalg.norm(centroids[:, None] - centroids[None], axis=-1)
  between = d[np.triu_indices(len(names), 1)]
  # Nearest-centroid classification of clips from their mean posture is mostly right.
  pred = np.argmin(np.linalg.norm(feats[:, None] - centroids[None], axis=-1), 1)
  assert (pred == labels).mean() > 0.8
  assert between.min() < 10 * within  # subtle: some styles are close


def test_unknown_style_is_named():
  with pytest.raises(ValueError, match="config.data.styles.*'bogus'"):
    synthetic.generate(styles=("neutral", "bogus"))


def test_split_by_clip_is_disjoint_seeded_and_per_label():
  labels = [0] * 14 + [1] * 7
  s = split_by_clip(labels, seed=0)
  assert s == split_by_clip(labels, seed=0) and s != split_by_clip(labels, seed=1)
  allidx = s["train"] + s["val"] + s["test"]
  assert sorted(allidx) == list(range(21))
  for lab, n in ((0, 14), (1, 7)):
    counts = [sum(labels[i] == lab for i in s[k]) for k in ("train", "val", "test")]
    assert counts == ([10, 2, 2] if n == 14 else [5, 1, 1])


def test_normalizer_drops_constant_dims_and_roundtrips():
  rng = np.random.default_rng(0)
  x = rng.normal(size=(100, 6)).astype(np.float32)
  x[:, 2] = 3.0
  n = Normalizer.fit([x[:50], x[50:]])
  assert n.kept.tolist() == [0, 1, 3, 4, 5]
  y = n.normalize(x)
  assert y.shape == (100, 5)
  np.testing.assert_allclose(y.mean(0), 0, atol=1e-5)
  np.testing.assert_allclose(n.denormalize(y), x, atol=1e-5)
  import jax.numpy as jnp
  np.testing.assert_allclose(np.asarray(n.denormalize(jnp.asarray(y))), x, atol=1e-5)
  lay = paper_layout(["a"], root_orientation_joint=None).select(n.kept)
  assert lay.root_pos == (0, 1, ABSENT) and lay.dim == 5


def test_window_sampler_is_a_pure_function_of_step():
  clips = [np.arange(40 * 3, dtype=np.float32).reshape(40, 3), np.ones((12, 3), np.float32)]
  s1 = WindowSampler(clips, [0, 1], length=8, batch_size=4, seed=5)
  s2 = WindowSampler(clips, [0, 1], length=8, batch_size=4, seed=5)
  assert s1.num_windows == 33 + 5 and s1.steps_per_pass == 9
  for step in (0, 3, 9, 20):
    b1, b2 = s1.batch(step), s2.batch(step)
    assert b1["frames"].shape == (4, 8, 3)
    np.testing.assert_array_equal(b1["frames"], b2["frames"])
  # Windows never straddle clips: consecutive frames differ by exactly one row.
  for step in range(9):
    f = s1.batch(step)["frames"]
    first = f[:, :, 0]
    ok = np.all(np.diff(first, axis=1) == 3, axis=1) | np.all(first == 1, axis=1)
    assert ok.all()
  # One epoch visits every window at most once.
  seen = np.concatenate([s1.batch(i)["frames"][:, 0, 0] for i in range(9)])
  real = seen[seen != 1]
  assert len(np.unique(real)) == len(real)


def test_sample_windows_seeded_per_label():
  clips = [np.random.default_rng(i).normal(size=(50, 3)).astype(np.float32) for i in range(4)]
  a, la = sample_windows(clips, [0, 0, 1, 1], 10, per_label=5, seed=1)
  b, _ = sample_windows(clips, [0, 0, 1, 1], 10, per_label=5, seed=1)
  assert a.shape == (10, 10, 3) and la.tolist() == [0] * 5 + [1] * 5
  np.testing.assert_array_equal(a, b)


def test_layout_validation_and_dict_roundtrip():
  lay = paper_layout(["r", "a", "b"])
  assert FrameLayout.from_dict(lay.to_dict()) == lay
  assert lay.scored_joints == (1, 2)
  with pytest.raises(ValueError, match="assigned twice"):
    FrameLayout(dim=6, root_pos=(0, 1, 2), root_vel=(3, 4, 5), rot_columns=((0, 1, 2),),
                joint_names=("j",), scored_joints=())


def test_label_one_hot_is_one_transform_applied_and_removed_once():
  from stylepred_jax.data.pipeline import (MotionDataset, append_one_hot, strip_one_hot,
                                           with_label_one_hot)
  from stylepred_jax.layout import FrameLayout
  lay = FrameLayout(dim=4, root_pos=(-1, -1, -1), root_vel=(-1, -1, -1), rot_columns=((1, 2, 3),),
                    joint_names=("root",), scored_joints=(0,))
  clips = [np.random.default_rng(i).normal(size=(5, 4)).astype(np.float32) for i in range(3)]
  ds = MotionDataset("t", lay, 25.0, ("a", "b", "c"), {"train": clips, "val": [], "test": []},
                     {"train": [2, 0, 1], "val": [], "test": []}, {"train": ["x", "y", "z"], "val": [], "test": []})
  oh = with_label_one_hot(ds)
  assert oh.layout.dim == 7 and oh.raw_columns == (4, 5, 6) and oh.label_one_hot
  for c, lab, x in zip(oh.clips["train"], ds.labels["train"], clips):
    np.testing.assert_array_equal(c[:, 4:], np.eye(3, dtype=np.float32)[np.full(5, lab)])
    np.testing.assert_array_equal(strip_one_hot(c, oh), x)
  np.testing.assert_array_equal(strip_one_hot(clips[0], ds), clips[0])      # none to strip
  w = np.stack(clips)                                                        # (3, 5, 4), one label each
  np.testing.assert_array_equal(append_one_hot(w, np.array([2, 0, 1]), 3), np.stack(oh.clips["train"]))
