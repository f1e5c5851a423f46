"""`python -m experiments.verdicts` = `stylepred-verdicts`: see `stylepred_jax/cli/verdicts.py`."""
from stylepred_jax.cli.verdicts import main

if __name__ == "__main__":
  main()
