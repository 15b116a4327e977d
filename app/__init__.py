"""The Qt calibration wizard (the only package that imports Qt)."""
