"""The shapes a result takes where it leaves the library for a file: a **row** of a Parquet table and a **JSON
record** (a summary, a settings record, a study's numbers, what the labelling page is sent).

A row maps each column to one scalar; the table's pyarrow schema (``log/schema.py``, ``replay/schema.py``,
``online/...``) says which columns and of which type, so a row builder names the schema it fills rather than
repeating it here. A JSON record holds only what ``json`` writes without a ``default``: strings, numbers,
booleans, null, and lists and objects of them.

Results that stay in the library and are read field by field are frozen dataclasses or a ``TypedDict`` of their
columns; ``dict[str, Any]`` is left to what holds objects of another library (a learner's keyword arguments, RNG
states) and to rows read back from a file whose schema the caller holds.
"""

from __future__ import annotations

from typing import TypeAlias

Scalar: TypeAlias = str | int | float | bool | None
"""One cell of a table: what a Parquet column of a primitive type holds."""

Row: TypeAlias = dict[str, Scalar]
"""One row of a table, a column name to its value; the table's pyarrow schema names the columns."""

JsonValue: TypeAlias = "str | int | float | bool | list[JsonValue] | tuple[JsonValue, ...] | dict[str, JsonValue] | None"
"""What ``json.dumps`` writes without a ``default`` (a tuple as a list)."""

JsonObject: TypeAlias = "dict[str, JsonValue]"
"""A JSON record: an object whose values are JSON."""
