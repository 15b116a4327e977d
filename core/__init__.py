"""The ground floor every layer may use: errors, warnings, records, atomic writes, trial kinds, input ranges, progress."""
