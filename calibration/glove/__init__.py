"""The glove's sensor models: counts-to-angle fits, lag, warm-up drift, and applying a calibration."""
