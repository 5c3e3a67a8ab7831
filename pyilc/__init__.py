"""pyilc: iterative learning control of a flexible arm over FMI."""

__version__ = "0.1.0"
