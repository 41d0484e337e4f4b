#!/usr/bin/env python
"""Generate and compile a model from the command line (the ``hbe build`` command).

    python build.py                      # the default subject (1.75 m, 77.7 kg male)
    python build.py my_subject.toml      # a subject or tree file
    python build.py --height 1.62 --mass 58 --sex female --check
"""

import sys

from hbe_sym.cli import main

if __name__ == "__main__":
    sys.exit(main(["build", *sys.argv[1:]]))
