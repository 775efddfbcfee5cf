"""The fault suite's folder on ``sys.path`` (appended, so that other folders' ``conftest``
modules keep precedence for their own tests); helpers are in ``faults_helpers``."""

import pathlib
import sys

HERE = str(pathlib.Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.append(HERE)
