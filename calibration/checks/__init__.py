"""Is it good? Trial quality, plausibility, the glove check, marker support, validation tables, the verdict."""
