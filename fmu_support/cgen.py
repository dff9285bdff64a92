"""C text from Python tables, for the generated headers of the native cores (bit-identical constants).

Numbers are written with ``repr()``, which round-trips: the C compiler reads back the very double the
Python core holds (checked here: every literal is parsed back with ``float()`` and compared bit for bit).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

_PLAIN_TEXT = re.compile(r"[A-Za-z0-9_ .,:;/*^+()'=-]*")


def c_double(value: float) -> str:
    """A C literal of the finite double ``value`` that the compiler reads back bit for bit (repr)."""
    number = float(value)
    text = repr(number)
    if text in ("inf", "-inf", "nan") or float(text).hex() != number.hex():
        raise ValueError(f"{value!r} has no C double literal")
    return text if any(c in text for c in ".e") else text + ".0"


def c_string(text: str) -> str:
    """A C string literal of plain ASCII ``text`` (letters, digits, blanks and punctuation, no escapes)."""
    if not _PLAIN_TEXT.fullmatch(text):
        raise ValueError(f"{text!r} is not plain text for a C string")
    return f'"{text}"'


def c_comment(text: str) -> str:
    """``text`` as a C comment (``*/`` is refused)."""
    if "*/" in text:
        raise ValueError(f"{text!r} would end the comment")
    return f"/* {text} */"


def initializer(name: str, items: Iterable[str], comment: str, width: int = 110) -> list[str]:
    """``#define name {item, item, ...}`` after its comment, wrapped at ``width`` with continuation lines."""
    lines = [c_comment(comment), f"#define {name} \\"]
    line = "    {"
    entries = list(items)
    for i, item in enumerate(entries):
        piece = item + ("," if i < len(entries) - 1 else "}")
        if len(line) + len(piece) + 3 > width:
            lines.append(line.rstrip() + " \\")
            line = "     "
        line += piece + " "
    lines.append(line.rstrip())
    return lines


def members(name: str, fields: Sequence[tuple[str, str]], comment: str) -> list[str]:
    """``#define name double field; /* comment */ ...``: struct members that several structs begin with."""
    width = max(len(field) for field, _ in fields)
    lines = [c_comment(comment), f"#define {name} \\"]
    lines += [f"    double {field + ';':<{width + 1}} {c_comment(text)} \\" for field, text in fields]
    lines[-1] = lines[-1][: -len(" \\")]
    return lines


def struct(name: str, fields: Sequence[tuple[str, str]], comment: str, first: str = "") -> list[str]:
    """``typedef struct name { [first] double field; /* comment */ ... } name;`` after its comment.

    ``first``: the name of a :func:`members` macro whose members come before ``fields``.
    """
    lines = [c_comment(comment), f"typedef struct {name} {{"]
    if first:
        lines.append(f"    {first}")
    if fields:
        width = max(len(field) for field, _ in fields)
        lines += [f"    double {field + ';':<{width + 1}} {c_comment(text)}" for field, text in fields]
    lines.append(f"}} {name};")
    return lines


def header(guard: str, comment: Sequence[str], body: Sequence[str], includes: Sequence[str] = ()) -> str:
    """A header file: the comment lines, the include guard, the includes and the body."""
    lines = ["/* " + comment[0]] + [" * " + line if line else " *" for line in comment[1:]]
    lines[-1] += " */"
    lines += [f"#ifndef {guard}", f"#define {guard}", ""]
    if includes:
        lines += [f"#include <{name}>" for name in includes] + [""]
    lines += list(body)
    lines += ["", "#endif", ""]
    return "\n".join(lines)
