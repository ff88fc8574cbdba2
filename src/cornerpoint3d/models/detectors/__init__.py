"""Detectors composed of parts passed in: single stage, two stage (a first stage + a RoI head)."""
