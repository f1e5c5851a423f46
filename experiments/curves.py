"""`python -m experiments.curves` = `stylepred-curves`: see `stylepred_jax/cli/curves.py`."""
from stylepred_jax.cli.curves import main

if __name__ == "__main__":
  main()
