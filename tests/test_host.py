"""`host.reuse_host_memory`: XLA:CPU's temp buffers stay mapped across executions."""
import os
import subprocess
import sys
import textwrap

import jax
import pytest

from stylepred_jax import host

# A jitted function whose sin(x) lives in its 128 MB temp buffer (the barrier materialises it).
_PROGRAM = textwrap.dedent("""
  import json, resource, sys
  from stylepred_jax import host
  applied = host.reuse_host_memory() if sys.argv[1] == "reuse" else {}
  import jax, jax.numpy as jnp
  f = jax.jit(lambda x, w: jnp.sum(jax.lax.optimization_barrier(jnp.sin(x)) * w))
  x, w = jnp.ones((32768, 1024)), jnp.float32(0.5)
  temp = f.lower(x, w).compile().memory_analysis().temp_size_in_bytes
  values, faults = [float(f(x, w)) for _ in range(3)], []
  for _ in range(3):           # the least of three windows of 3 calls (the kernel adds stray faults)
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    values += [float(f(x, w)) for _ in range(3)]
    faults.append((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0) / 3)
  faults = min(faults)
  print(json.dumps({"applied": applied, "temp": temp, "faults": faults, "values": values}))
""")


def _run(mode: str) -> dict:
  import json
  r = subprocess.run([sys.executable, "-c", _PROGRAM, mode], capture_output=True, text=True,
                     timeout=300)
  assert r.returncode == 0, r.stderr[-2000:]
  return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt: Linux only")
def test_reuse_host_memory_removes_the_per_execution_page_faults():
  default, reused = _run("default"), _run("reuse")
  assert reused["applied"] == {"heap": True, "sync_dispatch": True}
  assert default["temp"] >= 128 * 2**20
  if default["faults"] < 0.5 * default["temp"] / 4096:
    pytest.skip(f"this machine's allocator does not map the temp buffer afresh "
                f"({default['faults']:.0f} faults per call without the setting)")
  # Without the setting every call faults its temp buffer in again (32 k pages); with it, none.
  assert reused["faults"] < 0.02 * default["faults"], (reused["faults"], default["faults"])
  assert reused["values"] == default["values"]           # the same computation, the same bits


def test_reuse_host_memory_changes_nothing_once_the_backend_exists():
  jax.numpy.zeros(1).block_until_ready()                 # this process's backend exists
  before = jax.config.values["jax_cpu_enable_async_dispatch"]
  saved, host._applied = host._applied, None
  try:
    assert host.reuse_host_memory() == {"heap": False, "sync_dispatch": False}
    assert host.reuse_host_memory() == {"heap": False, "sync_dispatch": False}   # idempotent
  finally:
    host._applied = saved
  assert jax.config.values["jax_cpu_enable_async_dispatch"] == before


def test_machine_names_platform_cpus_and_model():
  """`host.machine()`, which the benchmarks print and `train_time.json` records: JAX's
  platform and device count, the CPU count, and on Linux the CPU model from /proc/cpuinfo."""
  desc = host.machine()
  assert desc.startswith(f"{jax.devices()[0].platform} x{jax.device_count()}, {os.cpu_count()} cpus")
  if sys.platform.startswith("linux"):
    with open("/proc/cpuinfo") as f:
      model = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), None)
    if model:
      assert model in desc
