"""A guarded workdir: one run at a time, stale locks taken over, unwritable workdirs named."""
import json
import os

import pytest

from conftest import run_experiment
from stylepred_jax import workdir as wd
from stylepred_jax.errors import ConfigError


def test_second_run_on_a_locked_workdir_stops_in_one_line(tmp_path):
  with wd.WorkdirLock(str(tmp_path)):
    rec = json.loads((tmp_path / wd.LOCK_NAME).read_text())
    assert rec["pid"] == os.getpid() and rec["host"] and "started" in rec
    r = run_experiment("train", f"--workdir={tmp_path}", timeout=300)
  assert r.returncode == 1
  err = [l for l in r.stderr.splitlines() if "is in use by" in l]
  assert len(err) == 1 and f"pid {os.getpid()}" in err[0], r.stderr[-2000:]
  assert "Traceback" not in r.stderr
  assert not (tmp_path / "checkpoints").exists()


def test_lock_is_reentrant_and_released(tmp_path):
  with wd.WorkdirLock(str(tmp_path)):
    with wd.WorkdirLock(str(tmp_path)):
      pass
    assert (tmp_path / wd.LOCK_NAME).read_text().strip()
  assert (tmp_path / wd.LOCK_NAME).read_text() == ""      # a clean exit leaves no stale record
  with wd.WorkdirLock(str(tmp_path)):                      # and it can be taken again
    pass


def test_stale_lock_of_a_dead_process_is_taken_over(tmp_path, caplog):
  (tmp_path / wd.LOCK_NAME).write_text(json.dumps({"pid": 999999, "host": "h", "command": "c",
                                                   "started": "then"}) + "\n")
  with wd.WorkdirLock(str(tmp_path)):
    rec = json.loads((tmp_path / wd.LOCK_NAME).read_text())
    assert rec["pid"] == os.getpid()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_unwritable_workdir_is_one_line(tmp_path):
  d = tmp_path / "ro"
  d.mkdir()
  d.chmod(0o500)
  try:
    with pytest.raises(ConfigError, match="is not writable"):
      wd.ensure_workdir(str(d))
  finally:
    d.chmod(0o700)


def test_workdir_that_cannot_be_created_is_one_line(tmp_path):
  (tmp_path / "file").write_text("x")
  with pytest.raises(ConfigError, match=r"--workdir=.*file/sub is not writable"):
    wd.ensure_workdir(str(tmp_path / "file" / "sub"))


def test_key_added_later_at_its_default_is_no_change(tmp_path, smoke):
  wd.check_config(smoke, str(tmp_path), writing=True)
  rec = json.loads((tmp_path / "config.json").read_text())
  del rec["data"]["on_bad_file"]                          # a workdir from before the key existed
  (tmp_path / "config.json").write_text(json.dumps(rec))
  wd.check_config(smoke, str(tmp_path), writing=False)     # default value: accepted
  smoke.data.on_bad_file = "skip"
  with pytest.raises(ConfigError, match=r"config\.data\.on_bad_file"):
    wd.check_config(smoke, str(tmp_path), writing=False)
