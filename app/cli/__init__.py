"""The headless front end: the `handcal` command (docs/cli.md). No Qt here; `handcal wizard` imports it lazily."""
