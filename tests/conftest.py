import os
import sys

# tests import the shared geometries module as `geometries`
sys.path.insert(0, os.path.dirname(__file__))
