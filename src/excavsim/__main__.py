"""``python -m excavsim``: the command line of :mod:`excavsim.cli`."""

from excavsim.cli import main

if __name__ == "__main__":
    main()
