"""Simulation layer: plants, contact, sensors, scenarios and the closed-loop runner.

Imports :mod:`sensorless.core`; nothing in the core imports this package.
"""
