"""`python -m experiments.export_bvh` = `stylepred-export-bvh`: see `stylepred_jax/cli/export_bvh.py`."""
from stylepred_jax.cli.export_bvh import main

if __name__ == "__main__":
  main()
