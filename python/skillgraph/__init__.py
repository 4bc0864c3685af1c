"""skillgraph from Python: the swarm simulator as a PettingZoo environment (:mod:`skillgraph.env`),
skills as numpy, PyTorch and ONNX actors (:mod:`skillgraph.skills`) and a client for the
skill-graph service (:mod:`skillgraph.client`). See ``docs/python.md``."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("skillgraph")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = ["__version__"]
