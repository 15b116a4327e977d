"""Test set-up: Qt offscreen unless a real display is present (xvfb-run gives one)."""
import os

if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
