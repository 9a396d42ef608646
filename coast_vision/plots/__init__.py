"""Overlays and figures. One module per stage; they draw results, they never compute them."""
