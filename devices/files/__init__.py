"""Files on disk: session folders, marker and glove file formats, the wizard's data folder."""
