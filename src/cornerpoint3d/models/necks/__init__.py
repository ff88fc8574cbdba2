"""Necks between the BEV backbone and the dense head: MSGM, sensor-direction channels."""
