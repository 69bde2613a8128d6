#!/usr/bin/env python3
"""Entry point: ``python run.py [SCENE]`` opens the program; ``python run.py --help`` lists commands."""

import sys

from realtime.cli import main

if __name__ == "__main__":
    sys.exit(main())
