"""posedyn: learn a pose dynamical system for contact tasks from a human demonstration."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("posedyn")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"
