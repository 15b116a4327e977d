"""Session files, marker and glove sources (simulator, replay, 5DT USB), recording. Pure numpy/scipy."""
