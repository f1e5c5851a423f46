"""`host.reuse_host_memory`: XLA:CPU's temp buffers stay mapped across executions;
`host.fuse_multi_output`: XLA:CPU's multi-output fusion."""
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


_ZEN1 = """processor\t: 0
vendor_id\t: AuthenticAMD
cpu family\t: 23
model\t\t: 1
model name\t: AMD EPYC
flags\t\t: fpu sse sse2 ssse3 fma sse4_2 avx f16c bmi1 avx2 smep bmi2 smap sha_ni

processor\t: 1
cpu family\t: 25
model\t\t: 17
flags\t\t: avx avx2 avx512f
"""
_SKYLAKE_X = ("cpu family\t: 6\nmodel\t\t: 85\nmodel name\t: Intel Xeon\n"
              "flags\t\t: sse4_2 avx avx2 fma avx512f avx512dq avx512bw avx512vl avx512_vnni\n")
_NEOVERSE = "processor\t: 0\nBogoMIPS\t: 50.00\nFeatures\t: fp asimd aes sve sve2 i8mm bf16 cpuid\n"


def test_cpu_features_read_family_model_and_vector_sets():
  """`host.cpu_features`: the first processor's family, model and vector instruction sets,
  which a model name like "AMD EPYC" does not tell apart (AVX2 and AVX-512 machines)."""
  assert host.cpu_features(_ZEN1) == "family 23 model 1; avx avx2 f16c fma"
  assert host.cpu_features(_SKYLAKE_X) == (
      "family 6 model 85; avx avx2 avx512_vnni avx512bw avx512dq avx512f avx512vl fma")
  assert host.cpu_features(_NEOVERSE) == "asimd bf16 i8mm sve sve2"
  assert host.cpu_features("") == ""
  if sys.platform.startswith("linux") and os.path.exists("/proc/cpuinfo"):
    with open("/proc/cpuinfo") as f:
      feats = host.cpu_features(f.read())
    assert feats in host.machine()
    if feats:
      assert host.machine().endswith(f" ({feats})")


def test_numerics_names_machine_versions_and_flags(monkeypatch):
  """`host.numerics()`, what a run's rounding depends on beside code and config."""
  import jaxlib
  monkeypatch.setenv("XLA_FLAGS", "--xla_backend_extra_options=opt_a")
  s = host.numerics()
  assert s == (f"{host.machine()}; jax {jax.__version__}, jaxlib {jaxlib.__version__}; "
               f"XLA_FLAGS --xla_backend_extra_options=opt_a")
  monkeypatch.delenv("XLA_FLAGS")
  assert host.numerics().endswith("; XLA_FLAGS none")


# Adam's update of one leaf: three loops over the same inputs, one with multi-output fusion.
_MOF_PROGRAM = textwrap.dedent("""
  import json, os, sys
  from stylepred_jax import host
  applied = host.fuse_multi_output() if sys.argv[1] == "fuse" else None
  import jax, jax.numpy as jnp
  def adam(p, g, m, v):
    m2, v2 = 0.9 * m + 0.1 * g, 0.999 * v + 0.001 * g * g
    return p - 0.01 * m2 / (jnp.sqrt(v2) + 1e-8), m2, v2
  x = jnp.linspace(-1.0, 1.0, 4096).reshape(64, 64)
  hlo = jax.jit(adam).lower(x, x * 0.5, x * 0.1, x * x).compile().as_text()
  loops = [ln for ln in hlo.splitlines() if " fusion(" in ln and "kind=kLoop" in ln]
  again = host.fuse_multi_output()
  print(json.dumps({"applied": applied, "again": again, "flags": os.environ.get("XLA_FLAGS", ""),
                    "loops": len(loops), "tuple_loops": sum("= (" in ln for ln in loops)}))
""")


def _run_mof(mode: str, flags: str) -> dict:
  import json
  env = dict(os.environ, XLA_FLAGS=flags)
  r = subprocess.run([sys.executable, "-c", _MOF_PROGRAM, mode], capture_output=True, text=True,
                     timeout=300, env=env)
  assert r.returncode == 0, r.stderr[-2000:]
  return json.loads(r.stdout.strip().splitlines()[-1])


def test_fuse_multi_output_merges_into_given_flags_and_fuses_the_update():
  """Called before JAX's backend exists, `fuse_multi_output` adds its option to the
  `--xla_backend_extra_options` already given (keeping them and the other flags), and the
  optimizer-like update compiles to one loop with three outputs instead of separate loops;
  once the backend exists a second call changes nothing and says it is in effect."""
  given = "--xla_cpu_enable_fast_min_max=false --xla_backend_extra_options=xla_pjrt_probe=1"
  plain, fused = _run_mof("plain", given), _run_mof("fuse", given)
  assert plain["tuple_loops"] == 0 and plain["loops"] >= 2
  assert fused["applied"] is True and fused["again"] is True
  assert fused["tuple_loops"] == 1 and fused["loops"] < plain["loops"]
  assert fused["flags"].split() == ["--xla_cpu_enable_fast_min_max=false",
                                    "--xla_backend_extra_options=xla_pjrt_probe=1,"
                                    "xla_cpu_use_multi_output_fusion"]


def test_fuse_multi_output_changes_nothing_once_the_backend_exists(monkeypatch):
  jax.numpy.zeros(1).block_until_ready()                 # this process's backend exists
  monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_min_max=false")
  assert host.fuse_multi_output() is False
  assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_fast_min_max=false"   # left as it was
