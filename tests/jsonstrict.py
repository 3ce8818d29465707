"""A strict JSON parser for the tests of every `--json` output (RFC 8259: no NaN, no Infinity)."""

import json


def _refuse(constant: str) -> None:
    raise ValueError(f"{constant} is not JSON")


def strict_loads(text: str):
    """json.loads raising ValueError on NaN, Infinity and -Infinity (json.loads takes them)."""
    return json.loads(text, parse_constant=_refuse)
