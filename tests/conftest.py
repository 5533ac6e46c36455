import os
import sys

# tests import the shared geometries module as `geometries`
sys.path.insert(0, os.path.dirname(__file__))

from hypothesis import settings  # noqa: E402

# Property tests are deterministic by default, so that a run (and CI) is reproducible: the
# same examples every run, cases once found by random search kept as @example. Random
# search for new counterexamples: HYPOTHESIS_PROFILE=explore pytest ...
settings.register_profile("deterministic", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "deterministic"))
