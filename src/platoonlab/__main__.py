"""``platoonlab`` and ``python -m platoonlab``: the command line, which answers Ctrl-C with
one line and exit code 130 from its first instant of platoonlab's code on.

Until the CLI's own handlers are in place, nothing has been written: a SIGINT ends the
process at once (no KeyboardInterrupt, so no traceback from whatever module was being
imported). Before this module runs, the interpreter's own start-up is not ours: SIGINT in its
first milliseconds kills it silently (signal 2, which a shell shows as 130), and one during
site's .pth processing prints site's traceback (README.md, measured)."""

import _signal  # the built-in module (already loaded): `signal` would import enum first, ~40 ms
import os as _os  # loaded by the interpreter's start-up
import sys


def _interrupted_at_startup(signum, frame):
    _os.write(2, b"interrupted\n")
    _os._exit(130)


if _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:  # not where the caller ignores it
    _signal.signal(_signal.SIGINT, _interrupted_at_startup)


def main() -> None:
    try:
        from .cli import main as cli_main

        if _signal.getsignal(_signal.SIGINT) is _interrupted_at_startup:  # the CLI installs its own now
            _signal.signal(_signal.SIGINT, _signal.default_int_handler)
        cli_main()
    except KeyboardInterrupt:  # between the two handlers
        sys.stderr.write("interrupted\n")
        sys.exit(130)


if __name__ == "__main__":
    main()
