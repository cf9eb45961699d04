"""A small declarative schema for TOML tables: each field has a name, a type with its allowed range,
a default (or is required) and a one-line doc. Validation returns a normalised copy (defaults
filled, vectors as tuples of float, paths resolved against the scene's folder) or raises SceneError
naming the file, the dotted key (``walls[2].normal``) and what was expected. The same declarations
render as Markdown tables for the README (``markdown()``).
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field as dc_field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from tetwear.errors import Raw, SceneError


class _Required:
    def __repr__(self):
        return "REQUIRED"


class _Absent:
    def __repr__(self):
        return "ABSENT"


REQUIRED = _Required()   # the key must be given
ABSENT = _Absent()       # optional without a default: normalised to None


class Where:
    """The position of a value in the scene (file and dotted key), for error messages."""

    def __init__(self, file: str, key: str = "", base_dir: Path | None = None):
        self.file = file
        self.key = key
        self.base_dir = base_dir if base_dir is not None else Path.cwd()

    def child(self, name: str) -> "Where":
        return Where(self.file, f"{self.key}.{name}" if self.key else name, self.base_dir)

    def item(self, i: int) -> "Where":
        return Where(self.file, f"{self.key}[{i}]", self.base_dir)

    def fail(self, expected: str, got: Any = None, hint: str | None = None):
        raise SceneError(self.file, self.key or "(top level)", expected, got, hint)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def suggest(word: str, options: Sequence[str]) -> str | None:
    """The option a misspelt or shortened word most likely meant, or None."""
    starts = [o for o in options if o.startswith(word) or word.startswith(o)]
    if len(starts) == 1:
        return starts[0]
    close = difflib.get_close_matches(word, list(options), n=1)
    return close[0] if close else None


def _fmt(x) -> str:
    if isinstance(x, float):
        return f"{x:g}"
    return str(x)


# --- value types ------------------------------------------------------------------------------

class Kind:
    """A value type: check() returns the normalised value or calls where.fail()."""

    def check(self, value, where: Where):
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError


@dataclass
class Number(Kind):
    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None

    def range_text(self) -> str:
        parts = []
        if self.gt is not None:
            parts.append(f"> {_fmt(self.gt)}")
        if self.ge is not None:
            parts.append(f">= {_fmt(self.ge)}")
        if self.lt is not None:
            parts.append(f"< {_fmt(self.lt)}")
        if self.le is not None:
            parts.append(f"<= {_fmt(self.le)}")
        return " and ".join(parts)

    def describe(self) -> str:
        r = self.range_text()
        return f"a number {r}" if r else "a number"

    def in_range(self, v: float) -> bool:
        return not ((self.gt is not None and not v > self.gt) or (self.ge is not None and not v >= self.ge)
                    or (self.lt is not None and not v < self.lt) or (self.le is not None and not v <= self.le))

    def check(self, value, where):
        if not _is_number(value):
            where.fail(self.describe(), value)
        v = float(value)
        if not math.isfinite(v) or not self.in_range(v):
            where.fail(self.describe(), value)
        return v


@dataclass
class Integer(Number):
    def describe(self) -> str:
        r = self.range_text()
        return f"an integer {r}" if r else "an integer"

    def check(self, value, where):
        if isinstance(value, bool) or not isinstance(value, int):
            where.fail(self.describe(), value)
        if not self.in_range(value):
            where.fail(self.describe(), value)
        return int(value)


@dataclass
class Boolean(Kind):
    def describe(self):
        return "true or false"

    def check(self, value, where):
        if not isinstance(value, bool):
            where.fail(self.describe(), value)
        return value


@dataclass
class String(Kind):
    choices: Sequence[str] | None = None

    def describe(self):
        if self.choices:
            return "one of " + ", ".join(f'"{c}"' for c in self.choices)
        return "a string"

    def check(self, value, where):
        if not isinstance(value, str) or (self.choices and value not in self.choices):
            hint = None
            if isinstance(value, str) and self.choices:
                close = suggest(value, self.choices)
                hint = f'did you mean "{close}"?' if close else None
            where.fail(self.describe(), value, hint)
        return value


@dataclass
class Vector(Kind):
    """A fixed-length list of numbers, e.g. a point [x, y, z] in m."""
    n: int = 3
    nonzero: bool = False       # rejects the zero vector (directions, normals)
    increasing: bool = False    # for [lo, hi] pairs
    element: Number | None = None
    integer: bool = False       # integers (indices) instead of floats

    def describe(self):
        text = f"a list of {self.n} {'integers' if self.integer else 'numbers'}"
        if self.element is not None and self.element.range_text():
            text += f" each {self.element.range_text()}"
        if self.nonzero:
            text += ", not all zero"
        if self.increasing:
            text += " in increasing order"
        return text

    def check(self, value, where):
        if not isinstance(value, (list, tuple)) or len(value) != self.n or not all(_is_number(v) for v in value):
            where.fail(self.describe(), value)
        if self.integer:
            if not all(isinstance(v, int) for v in value):
                where.fail(self.describe(), value)
            out = tuple(int(v) for v in value)
        else:
            out = tuple(float(v) for v in value)
        if not all(math.isfinite(v) for v in out):
            where.fail(self.describe(), value)
        if self.element is not None and not all(self.element.in_range(v) for v in out):
            where.fail(self.describe(), value)
        if self.nonzero and all(v == 0.0 for v in out):
            where.fail(self.describe(), value)
        if self.increasing and not all(a < b for a, b in zip(out, out[1:])):
            where.fail(self.describe(), value)
        return out


@dataclass
class Box(Kind):
    """An axis-aligned box [[x0, y0, z0], [x1, y1, z1]] in m with x0 < x1 etc."""

    def describe(self):
        return "a box [[x0, y0, z0], [x1, y1, z1]] with x0 < x1, y0 < y1, z0 < z1"

    def check(self, value, where):
        ok = (isinstance(value, (list, tuple)) and len(value) == 2
              and all(isinstance(c, (list, tuple)) and len(c) == 3 and all(_is_number(v) for v in c) for c in value))
        if not ok:
            where.fail(self.describe(), value)
        lo = tuple(float(v) for v in value[0])
        hi = tuple(float(v) for v in value[1])
        if not all(math.isfinite(v) for v in lo + hi) or not all(a < b for a, b in zip(lo, hi)):
            where.fail(self.describe(), value)
        return (lo, hi)


@dataclass
class FilePath(Kind):
    """A file, relative to the scene file's folder (or absolute); it must exist."""
    suffixes: Sequence[str] = ()

    def describe(self):
        if self.suffixes:
            return "the path of an existing " + " or ".join(self.suffixes) + " file (relative to the scene file)"
        return "the path of an existing file (relative to the scene file)"

    def check(self, value, where):
        if not isinstance(value, str) or not value:
            where.fail(self.describe(), value)
        p = Path(value)
        if not p.is_absolute():
            p = where.base_dir / p
        if self.suffixes and p.suffix.lower() not in self.suffixes:
            where.fail(self.describe(), value)
        if not p.is_file():
            where.fail(self.describe(), value, f"no such file: {p}")
        return p.resolve()


@dataclass
class ListOf(Kind):
    item_kind: Kind
    min_len: int = 0

    def describe(self):
        least = f" (at least {self.min_len})" if self.min_len else ""
        return f"a list{least} of {self.item_kind.describe()}"

    def check(self, value, where):
        if not isinstance(value, list) or len(value) < self.min_len:
            where.fail(self.describe(), value)
        return [self.item_kind.check(v, where.item(i)) for i, v in enumerate(value)]


@dataclass
class Field:
    name: str
    kind: Kind
    default: Any = REQUIRED
    doc: str = ""

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


Check = Callable[[dict, Where], None]


@dataclass
class Table(Kind):
    """A TOML table with known keys. `checks` run after the fields, on the normalised values, for
    rules that relate several keys (radius_min_m <= radius_max_m, exactly one of dt_s/dt_fraction)."""
    fields: Sequence[Field]
    doc: str = ""
    checks: Sequence[Check] = ()
    title: str = ""

    def describe(self):
        return "a table"

    def field_map(self) -> dict[str, Field]:
        return {f.name: f for f in self.fields}

    def check(self, value, where):
        if not isinstance(value, Mapping):
            where.fail(f"a table with keys {', '.join(f.name for f in self.fields)}", value)
        known = self.field_map()
        for key in value:
            if key not in known:
                close = suggest(key, list(known))
                where.child(key).fail("one of the keys " + ", ".join(known), Raw("an unknown key"),
                                      f"did you mean {close}?" if close else None)
        out = {}
        for f in self.fields:
            w = where.child(f.name)
            if f.name in value:
                out[f.name] = f.kind.check(value[f.name], w)
            elif f.required:
                w.fail(f.kind.describe(), Raw("nothing: the key is required"))
            elif f.default is ABSENT:
                out[f.name] = None
            elif isinstance(f.kind, Table) and isinstance(f.default, Mapping):
                out[f.name] = f.kind.check(f.default, w)   # an optional sub-table: its own defaults
            else:
                out[f.name] = f.default
        for check in self.checks:
            check(out, where)
        return out


@dataclass
class TableList(Kind):
    """A TOML array of tables ([[walls]])."""
    table: Kind   # Table or Variants
    min_len: int = 0

    def describe(self):
        return "an array of tables"

    def check(self, value, where):
        if not isinstance(value, list) or not all(isinstance(v, Mapping) for v in value) or len(value) < self.min_len:
            where.fail(f"an array of tables (at least {self.min_len})" if self.min_len else "an array of tables",
                       value)
        return [self.table.check(v, where.item(i)) for i, v in enumerate(value)]


@dataclass
class Variants(Kind):
    """A table whose `tag` key (``type``) picks one of several schemas. `options` is a callable so
    registries filled by other modules (wall types) are read when validation runs."""
    options: Callable[[], Mapping[str, Table]]
    tag: str = "type"

    def describe(self):
        return f"a table with {self.tag} = " + " | ".join(f'"{n}"' for n in self.options())

    def check(self, value, where):
        opts = self.options()
        w = where.child(self.tag)
        if self.tag not in value:
            w.fail(String(list(opts)).describe(), Raw("nothing: the key is required"))
        name = String(list(opts)).check(value[self.tag], w)
        return opts[name].check(value, where)


# --- helpers for checks -----------------------------------------------------------------------

def exactly_one(*names: str, required: bool = True) -> Check:
    """A check: exactly one (or, with required=False, at most one) of the keys is given."""
    def check(values: dict, where: Where):
        given = [n for n in names if values.get(n) is not None]
        if len(given) > 1:
            where.child(given[1]).fail(f"only one of {', '.join(names)}", Raw(f"both {given[0]} and {given[1]}"))
        if required and not given:
            where.child(names[0]).fail(f"one of {', '.join(names)}", Raw("none of them"))
    return check


# --- documentation ----------------------------------------------------------------------------

def _default_text(f: Field) -> str:
    if f.default is REQUIRED:
        return "**required**"
    if f.default is ABSENT:
        return "—"
    if isinstance(f.kind, Table):
        return "(table)"
    d = f.default
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, str):
        return f'"{d}"'
    if isinstance(d, (tuple, list)):
        return "[" + ", ".join(_fmt(x) for x in d) + "]"
    return _fmt(d)


def _kind_text(k: Kind) -> str:
    if isinstance(k, Table):
        return "table"
    if isinstance(k, TableList):
        return "array of tables"
    return k.describe().replace("|", "\\|")


def markdown(table: Table, heading: str, level: int = 3) -> str:
    """Markdown reference of a table and its sub-tables (one Markdown table each)."""
    lines = [f"{'#' * level} `{heading}`", ""]
    if table.doc:
        lines += [table.doc, ""]
    lines += ["| key | type | default | meaning |", "|---|---|---|---|"]
    nested = []
    for f in table.fields:
        doc = f.doc.replace("|", "\\|")
        lines.append(f"| `{f.name}` | {_kind_text(f.kind)} | {_default_text(f)} | {doc} |")
        if isinstance(f.kind, Table):
            nested.append((f"{heading}.{f.name}", f.kind))
        elif isinstance(f.kind, TableList):
            nested.append((f"[[{heading}.{f.name}]]", f.kind.table))
        elif isinstance(f.kind, ListOf) and isinstance(f.kind.item_kind, Table):
            nested.append((f"{heading}.{f.name}[]", f.kind.item_kind))
    lines.append("")
    for name, sub in nested:
        if isinstance(sub, Variants):
            for opt, t in sub.options().items():
                lines.append(markdown(t, f'{name} {sub.tag} = "{opt}"', level + 1))
        else:
            lines.append(markdown(sub, name, level + 1))
    return "\n".join(lines)
