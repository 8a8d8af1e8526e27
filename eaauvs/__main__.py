"""``python -m eaauvs``: the command line (:func:`eaauvs._cli.main`)."""

import sys

try:
    from ._cli import main

    code = main()
except KeyboardInterrupt:  # Ctrl-C before main() could answer it (it answers from its first line on)
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
    print("eaauvs: interrupted", file=sys.stderr)
    code = 130
sys.exit(code)
