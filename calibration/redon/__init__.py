"""Re-donning: a calibration carried to a new donning of the glove from a short glove-only session."""
