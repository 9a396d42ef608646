"""Renderers and a plant with known ground truth (for tests, samples and demos; never imported by the stages)."""
