"""Test set-up: Qt offscreen unless a real display is present (xvfb-run gives one)."""
import os

if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

# Lab Streaming Layer stays on 127.0.0.1 in every test (and in every child process a test starts):
# liblsl reads LSLAPICFG when it is first used. Forced, so a developer's own config cannot leak tests
# onto the lab network (test_lsl_config checks that liblsl really read this file).
os.environ["LSLAPICFG"] = os.path.join(os.path.dirname(os.path.abspath(__file__)), "lsl_loopback.cfg")
