"""plan-survey: certified-coverage UAV survey planning, MAVLink missions, built-in simulator."""
__version__ = "0.1.0"
