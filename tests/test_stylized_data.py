"""The real Bandai-Namco stylized walking sets (../shared/data/stylized)."""
import json

import numpy as np
import pytest

from stylepred_jax.data import bvh, stylized

pytestmark = pytest.mark.data


def test_all_bandai_files_load_and_roundtrip(stylized_root, tmp_path):
  files = sorted(stylized_root.glob("bandai*-walk/data/*.bvh"))
  assert len(files) == 175 + 30
  worst_write, worst_layout = 0.0, 0.0
  for i, f in enumerate(files):
    m = bvh.read(f)
    assert len(m.joint_names) == 22 and all(len(c) == 6 for c in m.channels)
    if i % 5:
      continue                                  # the FK checks on every fifth clip (time)
    fk = bvh.forward_kinematics(m)
    p = tmp_path / "rt.bvh"
    bvh.write(m, p)
    back = bvh.read(p)
    assert np.array_equal(back.values, m.values)
    worst_write = max(worst_write, np.abs(bvh.forward_kinematics(back) - fk).max())
    frames, layout = stylized.to_frames(m, fps=stylized.source_fps(m.frame_time), dtype=np.float64)
    again = stylized.from_frames(frames, layout, m, fps=stylized.source_fps(m.frame_time))
    worst_layout = max(worst_layout, np.abs(bvh.forward_kinematics(again) - fk).max())
  assert worst_write == 0.0 and worst_layout < 1e-5


def test_resampled_bandai_clip_is_continuous(stylized_root):
  f = sorted(stylized_root.glob("bandai2-walk/data/*.bvh"))[0]
  m = bvh.read(f)
  frames, layout = stylized.to_frames(m, fps=25.0)
  assert frames.dtype == np.float32
  assert len(frames) == int(np.floor((m.num_frames - 1) * 25.0 / 30.0 + 1e-9)) + 1
  assert layout.joint_names[0] == "Hips" and "joint_Root" not in layout.joint_names
  native, _ = stylized.to_frames(m, fps=30.0)
  step25 = np.abs(np.diff(frames[:, 6:], axis=0)).max()
  step30 = np.abs(np.diff(native[:, 6:], axis=0)).max()
  assert step25 < 1.5 * step30 < 1.0            # no jumps beyond the motion's own speed


def test_stylized_dataset_split_by_clip(stylized_root, tmp_path):
  from stylepred_jax.configs import stylized_walk
  from stylepred_jax import experiment as trainer
  c = stylized_walk.get_config("smoke")
  c.data.root = str(stylized_root / "bandai2-walk" / "data")
  exp = trainer.setup(c)
  ds = exp.dataset
  assert ds.label_names == ("active", "elderly", "exhausted", "feminine", "masculine", "normal", "youthful")
  counts = {s: 0 for s in ds.label_names}
  for split in ("train", "val", "test"):
    for lab in ds.labels[split]:
      counts[ds.label_names[lab]] += 1
  assert counts == {"active": 32, "elderly": 17, "exhausted": 23, "feminine": 27,
                    "masculine": 25, "normal": 24, "youthful": 27}
  from stylepred_jax.workdir import check_split
  path = check_split(exp.dataset, str(tmp_path), writing=True)
  saved = json.load(open(path))["splits"]
  train = {e["clip"] for e in saved["train"]}
  test = {e["clip"] for e in saved["test"]}
  assert train and test and not train & test
  for s in ds.label_names:                      # every style is in every split, ~5:1:1
    n = [sum(e["label"] == s for e in saved[k]) for k in ("train", "val", "test")]
    assert min(n) >= 1 and n[0] >= 3 * n[2]
  assert ds.layout.dim == 6 + 3 * ds.layout.num_joints and ds.clips["train"][0].shape[1] == ds.layout.dim


def test_train_evaluate_and_export_bvh(stylized_root, tmp_path):
  """Smoke run on the real set: results written per style; exported ground truth re-reads to the same frames."""
  from stylepred_jax.configs import stylized_walk
  from stylepred_jax.export import export
  from stylepred_jax import experiment as trainer
  from stylepred_jax.data.pipeline import sample_windows
  c = stylized_walk.get_config("smoke")
  c.data.root = str(stylized_root / "bandai2-walk" / "data")
  trainer.train_and_evaluate(c, str(tmp_path))
  saved = json.load(open(tmp_path / "eval" / "results.json"))
  assert set(saved["sets"]) == {"labelled4"}
  assert saved["sets"]["labelled4"]["horizons_ms"] == [80, 160, 320, 400, 560, 1000]
  avg = saved["sets"]["labelled4"]["labels"]["average"]
  assert avg["stylepred"]["n"] == avg["zero_velocity"]["n"] == 7 * 4
  assert avg["stylepred"]["n_clusters"] >= 7
  assert "| **average** | zero_velocity |" in (tmp_path / "eval" / "results.md").read_text()
  paths = export(c, str(tmp_path), str(tmp_path / "export"), per_style=1)
  assert len(paths) == 14 and all(p.endswith(("_pred.bvh", "_gt.bvh")) for p in paths)
  exp = trainer.setup(c, str(tmp_path))
  wins, _ = sample_windows(exp.dataset.clips["test"], exp.dataset.labels["test"], 50, 1, int(c.eval.seed))
  gt = bvh.read(paths[1])
  assert gt.num_frames == 50 and gt.frame_time == pytest.approx(1 / 25)
  frames, layout = stylized.to_frames(gt, fps=25.0, joints=[gt.joint_names.index(n) for n in exp.dataset.layout.joint_names[1:]])
  # Same rotations (the exp-maps may differ by 2 pi: unwrapping starts at another frame).
  from stylepred_jax.rotations import expmap_to_rotmat
  rot = lambda f: expmap_to_rotmat(np.asarray(f[:, 6:], np.float64).reshape(len(f), -1, 3))
  np.testing.assert_allclose(rot(frames), rot(wins[0]), atol=1e-4)
  np.testing.assert_allclose(frames[:, :3], wins[0][:, :3], atol=1e-3)      # root position (cm)


def test_bad_file_stops_or_is_skipped_and_listed(stylized_root, tmp_path):
  """`data.on_bad_file`: "error" names the file; "skip" leaves it out, logs it and lists it."""
  import shutil
  from stylepred_jax import experiment as trainer
  from stylepred_jax.configs import stylized_walk
  from stylepred_jax.errors import StylePredError
  src = sorted((stylized_root / "bandai2-walk" / "data").glob("*.bvh"))
  d = tmp_path / "data"
  d.mkdir()
  for p in src:
    shutil.copy(p, d / p.name)
  bad = d / src[3].name
  text = bad.read_text().splitlines()
  bad.write_text("\n".join(text[:-5] + ["1.0 2.0 not_a_number"]) + "\n")
  c = stylized_walk.get_config("smoke")
  c.data.root = str(d)
  with pytest.raises(StylePredError, match=bad.name):
    trainer.setup(c)
  c.data.on_bad_file = "skip"
  ds = trainer.setup(c).dataset
  assert [r["file"] for r in ds.skipped_files] == [str(bad)] and ds.skipped_files[0]["reason"]
  n = sum(len(v) for v in ds.clips.values())
  assert n == len(src) - 1
