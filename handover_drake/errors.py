"""The one error type for bad user input (files, names, values).

Its message is a single line that names the input and the fix; the CLI prints
it and exits with code 2. :func:`load_yaml_file` reads every YAML input file so.
"""

from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


class UserInputError(ValueError):
    """Bad input from a user: a missing file, an unknown name, a bad value. Line breaks in the
    message (from the input it quotes) are written as a literal \\n, so it stays one line."""

    def __init__(self, message: str) -> None:
        super().__init__("\\n".join(str(message).splitlines()))


def load_yaml_file(schema: type[T], path: Path, hint: str = "") -> T:
    """`path` read into the dataclass `schema` (Drake's yaml_load_typed); any YAML syntax or
    schema error becomes a one-line UserInputError naming the file (the error's first line,
    then `hint`), so no YAML file gives a traceback."""
    import yaml
    from pydrake.common.yaml import yaml_load_typed

    try:
        return yaml_load_typed(schema=schema, filename=str(path))
    except (yaml.YAMLError, RuntimeError, ValueError, TypeError, AssertionError, KeyError,
            AttributeError, IndexError) as error:
        lines = [line for line in str(error).splitlines() if line.strip()]
        message = lines[0] if lines else type(error).__name__
        raise UserInputError(f"{path}: {message}{hint}") from None
