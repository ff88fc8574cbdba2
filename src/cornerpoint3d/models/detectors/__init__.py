"""Detectors composed of parts passed in (single stage; two stage later)."""
