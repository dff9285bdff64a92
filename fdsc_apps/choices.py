"""The names the driving simulator offers on the command line, apart from :mod:`fdsc_apps.drive` so that
building the parser (``fdsc --help``, ``fdsc run``) loads no application."""

from __future__ import annotations

MANOEUVRES = {"iso3888": 0, "braking": 1, "sine-steer": 2}
"""``fdsc drive --manoeuvre`` names -> the VehicleManoeuvre FMU's ``manoeuvre`` (3 is a CSV file)."""
CUEINGS = {"classical": 0, "improved": 1, "none": 2}
"""``fdsc drive --cueing`` names -> the MotionCueing FMU's ``algorithm``."""
