"""Centres of rotation, reference angles, glove curve fits, validation, the pipeline and the CLI."""
