"""The package version, in a bottom-layer module so that io can name it in report.json
without importing the package facade."""
__version__ = "0.1.0"
