"""The toolkit version, written into every FMU it exports."""

__version__ = "0.1.0"
