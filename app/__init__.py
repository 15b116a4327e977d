"""The two front ends: the Qt calibration wizard (the only code that imports Qt) and the headless `handcal`
command (`app.cli`, no Qt)."""
