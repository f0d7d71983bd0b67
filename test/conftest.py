"""Pytest setup: import flex_deploy_sim from this checkout; find the venv's ROS packages."""

import os
from pathlib import Path
import sys

ROOT = str(Path(__file__).resolve().parent.parent)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
