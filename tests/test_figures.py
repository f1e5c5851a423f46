"""Kinematic trees, forward kinematics, figures, BVH export of synthetic data, TensorBoard events."""
import glob
import importlib.util
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stylepred_jax.data import bvh, h36m, stylized, synthetic

from conftest import run_experiment

HAS_VIZ = all(importlib.util.find_spec(m) is not None for m in ("matplotlib", "PIL"))


def _martinez_row_vector_fk(frames99: np.ndarray) -> np.ndarray:
  """Oracle: Martinez's `fkl` recursion (x = offset @ R_parent + x_parent, R = R_local @ R_parent)
  with scipy's rotation vectors, the global translation added at the root."""
  off = np.asarray(h36m.OFFSETS_MM)
  out = np.zeros((len(frames99), 32, 3))
  for t, f in enumerate(frames99):
    world = [None] * 32
    for i, p in enumerate(h36m.PARENTS):
      r = Rotation.from_rotvec(f[3 + 3 * i:6 + 3 * i]).as_matrix()
      if p < 0:
        world[i], out[t, i] = r, off[i] + f[:3]
      else:
        out[t, i] = off[i] @ world[p] + out[t, p]
        world[i] = r @ world[p]
  return out


def test_h36m_kinematics_match_the_martinez_recursion():
  rng = np.random.default_rng(0)
  x99 = rng.normal(0, 0.6, (6, 99))
  x99[:, :3] = rng.normal(0, 500, (6, 3))
  frames = h36m.with_root_velocity(x99.astype(np.float32)).astype(np.float64)
  got = bvh.forward_kinematics(h36m.to_motion(frames))
  np.testing.assert_allclose(got, _martinez_row_vector_fk(frames), atol=1e-6)
  # Extra columns (a label one-hot) are ignored.
  wide = np.concatenate([frames, np.ones((6, 15))], 1)
  np.testing.assert_allclose(bvh.forward_kinematics(h36m.to_motion(wide)), got, atol=1e-9)


def test_h36m_rest_pose_is_an_upright_figure():
  p = bvh.forward_kinematics(h36m.to_motion(np.zeros((1, 102))))[0]
  assert p[:, 1].min() < -850 and p[:, 1].max() > 600          # feet ~ -0.9 m, head above +0.6 m (mm, y up)
  assert len(bvh.bones(h36m.skeleton())) == 27                  # 31 children minus 4 zero offsets


def test_synthetic_tree_stands_and_walks_forward():
  clip = synthetic.generate(seed=0, clips_per_style=1, min_frames=100, max_frames=100)[0][0]
  pts = bvh.forward_kinematics(synthetic.to_motion(clip), end_sites=True)
  assert pts.shape == (100, 15 + 5, 3)
  assert -0.05 < pts[..., 1].min() < 0.2                          # toes near the ground
  head = pts[:, 15]                                               # head End Site
  assert np.all(head[:, 1] > 1.5)
  travel = pts[-1, 0] - pts[0, 0]
  assert travel[2] > 1.0 and abs(travel[0]) < 0.2                 # walks along +z, its facing
  # The lower legs swing about the hips: left ankle moves forward and back.
  assert np.ptp(pts[:, 11, 2] - pts[:, 0, 2]) > 0.2


def test_from_frames_round_trip_on_the_synthetic_tree(tmp_path):
  clip = synthetic.generate(seed=1, clips_per_style=1, min_frames=40, max_frames=40)[0][0]
  m = synthetic.to_motion(clip)
  bvh.write(m, tmp_path / "a.bvh")
  back = bvh.read(tmp_path / "a.bvh")
  frames, lay = stylized.to_frames(back, fps=25.0)
  assert lay.joint_names == synthetic.JOINTS
  r0 = Rotation.from_rotvec(clip[:, 6:].reshape(-1, 3).astype(np.float64)).as_matrix()
  r1 = Rotation.from_rotvec(frames[:, 6:].reshape(-1, 3).astype(np.float64)).as_matrix()
  np.testing.assert_allclose(r1, r0, atol=1e-5)


@pytest.mark.skipif(not HAS_VIZ, reason="needs the viz extra (matplotlib, Pillow)")
def test_plot_export_and_curves_on_the_smoke_workdir(smoke_workdir):
  from PIL import Image
  w = smoke_workdir
  out = run_experiment("plot", f"--workdir={w}", f"--others={w}", "--names=a,b", "--label=old",
                       "--index=1", "--gif_past=4")
  assert out.returncode == 0, out.stderr[-2000:]
  stem = w / "plots" / "labelled4_old_001"
  rec = json.load(open(f"{stem}.json"))
  assert rec["horizons_ms"] == [80, 160, 320, 400, 560, 1000]
  gt = np.asarray(rec["ground_truth"])
  assert gt.shape == (25, 20, 3) and np.asarray(rec["past"]).shape == (10, 20, 3)
  np.testing.assert_allclose(rec["predictions"]["a"], rec["predictions"]["b"])
  assert rec["euler_error_rad"]["a"][0] > 0
  with Image.open(f"{stem}.gif") as g:
    assert g.n_frames == 4 + 25
  with Image.open(f"{stem}.png") as im:
    assert im.size[0] > 600
  assert not glob.glob(str(w / "plots" / ".*tmp*"))               # atomic writes leave nothing
  bad = run_experiment("plot", f"--workdir={w}", "--label=nope")
  assert bad.returncode == 1 and "--label='nope'" in bad.stderr

  out = run_experiment("export_bvh", f"--workdir={w}", f"--out={w}/export")
  assert out.returncode == 0, out.stderr[-2000:]
  files = sorted((w / "export").glob("*.bvh"))
  assert len(files) == 2 * 7                                      # pred + gt, one window per style
  m = bvh.read(files[0])
  assert m.joint_names == list(synthetic.JOINTS) and m.num_frames == 10 + 25

  out = run_experiment("curves", f"--workdir={w}", config=None)
  assert out.returncode == 0, out.stderr[-2000:]
  assert (w / "curves.png").is_file()
  head = open(w / "curves.csv").readline().strip().split(",")
  assert head[0] == "step" and "loss" in head and "p_teacher" in head


@pytest.mark.skipif(importlib.util.find_spec("sklearn") is None, reason="needs the viz extra (scikit-learn)")
def test_style_space_over_seeds_on_the_smoke_workdir(smoke_workdir, tmp_path):
  """`--pair` once per seed: each seed's figures and the seed-aware paired difference."""
  w, out_dir = smoke_workdir, tmp_path / "fig4"
  out = run_experiment("style_space", f"--workdir={out_dir}", f"--pair={w}:{w}", f"--pair={w}:{w}",
                       "--windows_per_label=8")
  assert out.returncode == 0, out.stderr[-2000:]
  res = json.load(open(out_dir / "style_space.json"))
  assert len(res["models"]) == 2 and len(res["seeds"]) == 2
  (d,) = res["paired_over_seeds"].values()
  assert d["n_seeds"] == [2, 2] and d["n_clusters"] == 7
  assert d["silhouette"]["mean"] == 0 and d["silhouette"]["per_seed"] == [0.0, 0.0]
  assert not d["knn_accuracy"]["excludes_zero"]
  bad = run_experiment("style_space", f"--workdir={out_dir}", "--pair=only_one_dir")
  assert bad.returncode != 0 and "expected A_DIR:B_DIR" in bad.stderr
