"""FMI 2.0 co-simulation workbench for AUV depth control under waves."""

from cosim.errors import CosimError

__version__ = "0.1.0"
__all__ = ["CosimError", "__version__"]
