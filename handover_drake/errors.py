"""The one error type for bad user input (files, names, values).

Its message is a single line that names the input and the fix; the CLI prints
it and exits with code 2.
"""


class UserInputError(ValueError):
    """Bad input from a user: a missing file, an unknown name, a bad value."""
