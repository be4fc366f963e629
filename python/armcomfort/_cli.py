"""The ``armcomfort`` console script: the same command-line code as the binary."""

import sys

from . import _armcomfort


def main() -> None:
    """Runs ``armcomfort`` with ``sys.argv`` and exits with its status."""
    argv = ["armcomfort", *sys.argv[1:]]
    sys.stdout.flush()
    sys.exit(_armcomfort.cli_main(argv))


if __name__ == "__main__":
    main()
