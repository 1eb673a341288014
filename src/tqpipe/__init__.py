"""tqpipe — TianQin orbits, closed-loop jitter, noise, TDI and TTL estimation."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("tqpipe")
except PackageNotFoundError:  # running from a source tree without install
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
