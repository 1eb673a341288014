"""Test helpers of tqpipe (like ``xarray.testing``): simulators for tests and benchmarks only.

Nothing in the shipped pipeline imports this package; :mod:`tqpipe.testing.toy` holds the
small exact simulators that validate the TDI engine.
"""
