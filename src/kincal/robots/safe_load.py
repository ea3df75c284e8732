"""Bounded parsing of robot files: YAML and JSON that cannot exhaust memory or the stack.

A robot file is small, flat data written by a person. Plain ``yaml.safe_load`` accepts anchors
and aliases, so ten lines of nested aliases (a "billion laughs" file) expand to gigabytes, and
both YAML and JSON recurse once per nesting level. The loaders here refuse what a robot file
never needs, before it can cost memory or stack:

* files larger than :data:`MAX_BYTES`;
* YAML documents that would expand, aliases (``*a``) resolved, to more than :data:`MAX_NODES`
  values: refused while being read, before anything expands them;
* nesting deeper than :data:`MAX_DEPTH` (a robot file needs 4 levels);
* the same key twice in one mapping (YAML and JSON would silently keep the last);
* ``NaN`` / ``Infinity`` literals in JSON.

Every refusal is a :class:`~kincal.errors.KincalInputError` naming the file (and the line for
YAML), so the command line prints one line and exits with status 2.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

from ..errors import KincalInputError
from ..fileio import json_loads, read_input

__all__ = ["MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "line_of", "load_document", "parse_json", "parse_yaml"]

#: Largest robot file read, bytes. The longest built-in file is about 4 kB.
MAX_BYTES = 1_000_000
#: Deepest nesting of mappings and lists accepted (a robot file uses 4: joints → joint → limits).
MAX_DEPTH = 20
#: Most values (scalars, lists, mappings) a YAML document may hold with its aliases expanded; a
#: 7-joint robot file with a coupling matrix has about 300.
MAX_NODES = 20_000


class _RefusedInput(Exception):
    """Raised inside the YAML composer; carries the message and the 1-based line."""

    def __init__(self, message: str, line: int | None):
        super().__init__(message)
        self.message, self.line = message, line


def _loader_base(yaml):
    """``yaml.SafeLoader``, or the same with libyaml's C scanner and parser as its event source
    when PyYAML has them (about 10× faster on the built-in files' long ``source`` texts). Either
    way the composing stays PyYAML's Python ``Composer``, which :class:`_BoundedSafeLoader`
    bounds; libyaml's own C composer (``CSafeLoader``) would bypass those limits."""
    try:
        from yaml.cyaml import CParser as parser
    except ImportError:  # PyYAML built without libyaml
        return yaml.SafeLoader

    class _Base(yaml.composer.Composer, parser, yaml.constructor.SafeConstructor, yaml.resolver.Resolver):
        def __init__(self, stream):
            parser.__init__(self, stream)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)

    return _Base


@cache
def _bounded_loader():
    """The loader class of :func:`parse_yaml`, made on first use: PyYAML is imported only when a
    YAML file is parsed (the built-in robots load from their JSON index, see
    :mod:`kincal.robots.builtin`)."""
    import yaml

    class _BoundedSafeLoader(_loader_base(yaml)):
        """``yaml.SafeLoader`` with bounded alias expansion and nesting, refusing duplicate keys.

        Aliases are allowed (PyYAML's own ``dump`` writes them for shared lists), but the document's
        size *with every alias expanded* is counted while it is composed, and the document is refused
        as soon as it passes :data:`MAX_NODES`: a "billion laughs" file stops after a few thousand
        nodes instead of expanding to gigabytes in whatever later walks it.
        """

        def __init__(self, stream):
            super().__init__(stream)
            self._depth = 0
            self._expanded = {}  # id(node) -> node count with aliases expanded

        def compose_node(self, parent, index):
            event = self.peek_event()
            line = event.start_mark.line + 1 if event.start_mark is not None else None
            self._depth += 1
            if self._depth > MAX_DEPTH:
                raise _RefusedInput(f"nested more than {MAX_DEPTH} levels deep", line)
            try:
                node = super().compose_node(parent, index)
            finally:
                self._depth -= 1
            size = self._expanded.get(id(node))
            if size is None:
                if isinstance(node, yaml.SequenceNode):
                    size = 1 + sum(self._expanded[id(c)] for c in node.value)
                elif isinstance(node, yaml.MappingNode):
                    size = 1 + sum(self._expanded[id(k)] + self._expanded[id(v)] for k, v in node.value)
                else:
                    size = 1
                self._expanded[id(node)] = size
            if size > MAX_NODES:
                raise _RefusedInput(f"the document expands to more than {MAX_NODES} values (YAML aliases "
                                    f"referring to aliases: a 'billion laughs' file?)", line)
            return node

        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                except TypeError:  # an unhashable key; the base class reports it
                    break
                if duplicate:
                    raise _RefusedInput(f"key {key!r} appears twice in the same mapping", key_node.start_mark.line + 1)
                seen.add(key)
            return super().construct_mapping(node, deep=deep)


    _BoundedSafeLoader.add_constructor("tag:yaml.org,2002:map", _BoundedSafeLoader.construct_mapping)
    return _BoundedSafeLoader


def parse_yaml(text: str, file: str = "<robot>", lines: dict | None = None):
    """Parse one YAML document under the limits of this module.

    Parameters
    ----------
    lines : dict, optional
        Filled with the 1-based line of every key and list item, by key path as kincal's error
        messages write it (``"joints[3].alpha"``, ``"controller.coupling[2]"``).

    Raises
    ------
    KincalInputError
        Syntax errors, alias expansion beyond :data:`MAX_NODES`, nesting deeper than
        :data:`MAX_DEPTH`, duplicate keys (the message names ``file`` and the line).
    """
    import yaml

    _check_size(len(text.encode("utf-8", "surrogatepass")), file)
    try:
        loader = _bounded_loader()(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            if lines is not None:
                lines.update(_key_lines(node))
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except _RefusedInput as exc:
        raise KincalInputError(exc.message, file=file, row=exc.line, hint="check that this is a robot file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        if "maximum nesting depth" in problem:  # libyaml's own limit, met while it looks ahead
            raise KincalInputError(f"nested more than {MAX_DEPTH} levels deep", file=file,
                                   row=None if mark is None else mark.line + 1,
                                   hint="check that this is a robot file") from None
        raise KincalInputError(f"not valid YAML: {problem}", file=file,
                               row=None if mark is None else mark.line + 1, hint="fix the syntax") from None


def _key_lines(root) -> dict[str, int]:
    """Key path → 1-based line for every mapping key and list item (iterative; the size is bounded
    by :data:`MAX_NODES` because aliases were counted while composing)."""
    import yaml

    out: dict[str, int] = {}
    stack = [(root, "")]
    while stack:
        node, path = stack.pop()
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                if isinstance(k, yaml.ScalarNode):
                    p = f"{path}.{k.value}" if path else str(k.value)
                    out.setdefault(p, k.start_mark.line + 1)
                    stack.append((v, p))
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                p = f"{path}[{i + 1}]"
                out.setdefault(p, v.start_mark.line + 1)
                stack.append((v, p))
    return out


def line_of(key: str, lines: dict[str, int]) -> int | None:
    """The line of ``key`` or, if it is missing from the file, of its closest enclosing key."""
    while key:
        if key in lines:
            return lines[key]
        cut = max(key.rfind("."), key.rfind("["))
        key = key[:cut] if cut > 0 else ""
    return None


def _no_constant(name):
    raise _RefusedInput(f"{name} is not a JSON number", None)


def _depth(value, limit: int) -> int:
    """Nesting depth of lists / dicts, iteratively (no recursion), stopping past ``limit``."""
    stack, deepest = [(value, 1)], 0
    while stack:
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            deepest = max(deepest, d)
            if deepest > limit:
                return deepest
            stack.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))
    return deepest


def parse_json(text: str, file: str = "<robot>"):
    """Parse a JSON document under the limits of this module (see :func:`parse_yaml`)."""
    _check_size(len(text.encode("utf-8", "surrogatepass")), file)
    try:
        data, twice = json_loads(text, parse_constant=_no_constant)
        if twice is not None:
            raise _RefusedInput(f"key {twice!r} appears twice in the same object", None)
    except _RefusedInput as exc:
        raise KincalInputError(exc.message, file=file, hint="fix the file") from None
    except json.JSONDecodeError as exc:
        raise KincalInputError(f"not valid JSON: {exc.msg}", file=file, row=exc.lineno,
                               hint="fix the syntax") from None
    except RecursionError:  # deeper than the C scanner goes: far past the limit below
        data = None
        deep = True
    else:
        deep = _depth(data, MAX_DEPTH) > MAX_DEPTH
    # The size cap bounds what json.loads builds; the nesting is checked on the result, iteratively.
    if deep:
        raise KincalInputError(f"nested more than {MAX_DEPTH} levels deep", file=file,
                               hint="a robot file is flat data; check the file")
    return data


def _check_size(n_bytes: int, file: str) -> None:
    if n_bytes > MAX_BYTES:
        raise KincalInputError(f"file is {n_bytes} bytes, larger than the {MAX_BYTES} bytes a robot file may have",
                               file=file, hint="check that this is a robot file")


def load_document(path: str | Path, label: str | None = None, lines: dict | None = None):
    """Read and parse a robot file: JSON if its suffix is ``.json``, YAML otherwise.

    The size is checked before the file is read, so a huge file costs no memory. ``lines`` (YAML
    only) is filled as in :func:`parse_yaml`.
    """
    p = Path(path)
    label = str(path) if label is None else label
    try:
        size = p.stat().st_size
    except OSError:
        size = 0  # missing or unreadable: read_input names the problem
    _check_size(size, label)
    # Bounded: a file that grew, or a device reporting size 0, stops at the limit.
    raw = read_input(p, MAX_BYTES, "a robot file", text=False, label=label)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise KincalInputError(f"not UTF-8 text (byte {exc.start})", file=label,
                               hint="save the file as UTF-8") from None
    if text.startswith("\ufeff"):
        text = text[1:]
    return parse_json(text, label) if p.suffix.lower() == ".json" else parse_yaml(text, label, lines)
