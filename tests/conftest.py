"""Shared test configuration.

Hypothesis runs derandomized (a fixed example sequence) so that a CI run is reproducible:
a property failure shows up on every run, not by chance. Set HYPOTHESIS_PROFILE=explore to
search new examples locally.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None)
settings.register_profile("explore", derandomize=False, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
