"""Offline analysis of recorded robot logs: robot and log configuration, threshold
calibration, collision events. Imports core; never imported by it or by sim."""
