"""Shared pytest set-up.

Under CI (the CI environment variable set, as .ci/run has it) hypothesis draws the same
examples every run (derandomize) and keeps no example database: a landing must not fail by
the luck of one draw. Locally it explores freshly each run; HYPOTHESIS_PROFILE=ci reproduces CI.
"""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, database=None, deadline=None)
settings.register_profile("dev", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev"))
