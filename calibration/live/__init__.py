"""Calibrated angles live: the live angle estimates of a recording, the LSL angle stream, re-zero."""
