#!/usr/bin/env python3
"""Entry point: ``python run.py [SCENE]`` opens the program; ``--help`` lists the commands."""

import sys

from realtime.cli import main

if __name__ == "__main__":
    sys.exit(main())
