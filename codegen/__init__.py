"""esostc: symbolic ESO-STC controller -> discretised law -> verified embedded C."""

__version__ = "0.6.1"
GENERATOR = f"esostc {__version__}"
