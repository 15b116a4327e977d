"""Where the data come from, pure numpy/scipy: files on disk (`files`), live sources (`live`), the simulator
(`simulator`), and the samples themselves (markers, glove, labels, gap filling, label swaps)."""
