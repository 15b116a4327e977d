"""The one exception type for bad user input."""


class InputError(ValueError):
    """Bad input: a one-line message that starts with the file (and row, field or label) at fault."""

    def __init__(self, where, problem: str | None = None):
        message = str(where) if problem is None else f"{where}: {problem}"
        super().__init__(" ".join(message.split()))
