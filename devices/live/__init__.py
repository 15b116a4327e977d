"""Live sources: the 5DT glove over USB HID, trackers over LSL, ring buffers, crash-safe recording, replay."""
