"""Frames more than one test module uses."""

from __future__ import annotations

import pytest

from coast_vision.sim import carm


@pytest.fixture(scope="session")
def soft_edged_frame():
    """The path_stress frame (seeded render, 'issue ranges', seed 17): a clean 11.9 mm vessel
    (4000 photons) with a 1 mm wall at 0.22 mm/px, whose projected edges fall over 8 px as a
    nearly linear ramp. At the default blur Canny's maxima wander across the flat gradient and
    break the walls into pieces under min_chain_px: the bend's edges were dropped.

    Returns (image, truth); treat both as read-only."""
    return carm.render(a_mm=51.43450525320197, delta_mm=66.42460247692325,
                       theta_deg=38.94636757466012, turn="left", mm_per_px=0.21757785570298918,
                       seed=5062, size_px=640, heading_deg=-91.33008881085455,
                       exit_mm=30.27863905727257, photons=4000.0, guidewire=True, text=True,
                       vessel_diameter_mm=11.929673129779285, wall_mm=1.0258856655686173,
                       require_in_view_mm=10.0)
