"""``platoonlab`` and ``python -m platoonlab``: the command line, which answers Ctrl-C with
one line and exit code 130 from its first instant (the imports of the CLI included)."""

import sys


def main() -> None:
    try:
        from .cli import main as cli_main

        cli_main()
    except KeyboardInterrupt:  # before the CLI's own handlers are in place
        sys.stderr.write("interrupted\n")
        sys.exit(130)


if __name__ == "__main__":
    main()
