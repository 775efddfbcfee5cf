"""Package layout only (everything else is in pyproject.toml).

The engine lives in ``hairgraph/`` and the node library in the top-level ``nodes/`` folder,
which installs as ``hairgraph.nodes`` (never as a top-level module called ``nodes``).
pyproject.toml cannot map a folder to a subpackage and still discover the subpackages
of both, so the list is computed here.
"""

from setuptools import find_packages, setup

packages = ["hairgraph", *(f"hairgraph.{p}" for p in find_packages("hairgraph"))]
packages += ["hairgraph.nodes", *(f"hairgraph.nodes.{p}" for p in find_packages("nodes"))]

setup(packages=packages, package_dir={"hairgraph": "hairgraph", "hairgraph.nodes": "nodes"})
