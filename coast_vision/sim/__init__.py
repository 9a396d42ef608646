"""Renderers and a plant with known ground truth.

For tests, samples and demos; the stages never import it.
"""
