"""What a calibration leaves behind: calibration.json, report.html and its plots, a study summary, OpenSim files."""
