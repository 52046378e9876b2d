"""The one YAML loader of the package: ``yaml.safe_load`` semantics, made strict for files from strangers.

Every YAML file the package reads (the fit config, the scene file) goes through :func:`load_yaml`, which is
``safe_load`` (a :class:`yaml.SafeLoader` subclass: plain data only, no code) plus three refusals, each an
:class:`~naraehon_fit.errors.InputError` naming the file and line:

* a **duplicate key** in any mapping (``safe_load`` silently keeps the last one): the error gives the line of
  the second occurrence, the key path and the line of the first;
* a document whose nodes, **after alias expansion**, number more than :data:`MAX_NODES` (a "billion laughs"
  alias bomb is refused before anything walks the expanded tree), or an alias that refers to itself;
* nesting deeper than :data:`MAX_DEPTH` (aliases counted expanded), which would otherwise overflow the stack.

Aliases, anchors and merge keys (``<<: *base``) within those limits load as ``safe_load`` loads them; a key
given beside a merge key overrides the merged one (YAML's merge rule), which is not a duplicate.
"""

from __future__ import annotations

from typing import Any

import yaml

from naraehon_fit.errors import InputError

__all__ = ["MAX_DEPTH", "MAX_NODES", "key_path", "load_yaml", "node_lines"]

#: the most nodes (scalars, sequences, mappings) a document may have with its aliases expanded.
MAX_NODES = 100_000
#: the deepest nesting of sequences and mappings a document may have with its aliases expanded.
MAX_DEPTH = 64

_MERGE_TAG = "tag:yaml.org,2002:merge"


def key_path(loc: tuple | list) -> str:
    """A key path as the error messages write it: ``("measurements", 2, "colum")`` -> ``measurements[2].colum``."""
    s = ""
    for part in loc:
        if isinstance(part, int):
            s += f"[{part}]"
        else:
            s += ("." if s else "") + str(part)
    return s


class _StrictLoader(yaml.SafeLoader):
    """``SafeLoader`` that bounds the nesting depth while composing (PyYAML's composer recurses per level)."""

    def __init__(self, stream: str, file: str):
        super().__init__(stream)
        self.file = file
        self.depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self.depth += 1
        try:
            if self.depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise InputError(f"YAML nested deeper than {MAX_DEPTH} levels", file=self.file, line=mark.line + 1)
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        """As ``SafeLoader``'s, with a scalar it cannot convert (an int of 5,000 digits, a 13th month) a YAML error
        at the scalar's line instead of a bare ValueError."""
        try:
            return super().construct_object(node, deep)
        except (ValueError, OverflowError) as e:
            raise yaml.constructor.ConstructorError(None, None, f"{node.value!r:.60}: {e}", node.start_mark) from None


def load_yaml(text: str, file: str) -> tuple[Any, yaml.Node | None]:
    """The data of the single YAML document ``text`` (None for an empty one) and its composed node tree (for the
    lines of its keys), checked as the module docstring says.

    **Raises:** :class:`~naraehon_fit.errors.InputError` naming ``file`` and the line, for invalid YAML
    (``invalid YAML: ...``), a duplicate key, an alias bomb, a recursive alias or too deep a nesting.
    """
    loader = None
    try:
        loader = _StrictLoader(text, file)
        node = loader.get_single_node()
        if node is None:
            return None, None
        _Checker(loader, file).measure(node, 1, ())
        return loader.construct_document(node), node
    except yaml.reader.ReaderError as e:  # a character YAML does not allow: no mark, a position
        line = text.count("\n", 0, e.position) + 1
        char = e.character if isinstance(e.character, int) else ord(e.character)
        raise InputError(f"invalid YAML: {e.reason} (character #x{char:04x})", file=file, line=line) from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        msg = getattr(e, "problem", None) or str(e)
        context, where = getattr(e, "context", None), getattr(e, "context_mark", None)
        if context:  # "found duplicate anchor 'a'; first occurrence" (line 3): "second occurrence"
            msg = f"{context}{'' if where is None else f' (line {where.line + 1})'}: {msg}"
        raise InputError(f"invalid YAML: {msg}", file=file, line=None if mark is None else mark.line + 1) from None
    finally:
        if loader is not None:
            loader.dispose()


class _Checker:
    """One walk over the distinct nodes of a composed tree: duplicate keys, expanded size and depth, cycles."""

    def __init__(self, loader: _StrictLoader, file: str):
        self.loader = loader
        self.file = file
        self.memo: dict[int, tuple[int, int]] = {}  # id(node) -> (expanded size, expanded height)
        self.open: set[int] = set()  # the nodes on the current path (an alias to one is a cycle)

    def fail(self, msg: str, node: yaml.Node, loc: tuple = ()) -> InputError:
        return InputError(msg, file=self.file, line=node.start_mark.line + 1, key=key_path(loc) if loc else None)

    def measure(self, node: yaml.Node, depth: int, loc: tuple) -> tuple[int, int]:
        """The expanded size and height of ``node``, found ``depth`` levels down at key path ``loc``."""
        if id(node) in self.open:
            raise self.fail("a YAML alias refers to the node that contains it (recursive alias)", node, loc)
        if id(node) not in self.memo:
            self.open.add(id(node))
            self.memo[id(node)] = self._measure_children(node, depth, loc)
            self.open.discard(id(node))
        size, height = self.memo[id(node)]
        if depth + height > MAX_DEPTH:
            raise self.fail(f"YAML nested deeper than {MAX_DEPTH} levels (aliases expanded)", node, loc)
        return size, height

    def _measure_children(self, node: yaml.Node, depth: int, loc: tuple) -> tuple[int, int]:
        if isinstance(node, yaml.MappingNode):
            self._check_duplicates(node, loc)
            children = [(k, ()) for k, _ in node.value] + [(v, (_name(k),)) for k, v in node.value]
        elif isinstance(node, yaml.SequenceNode):
            children = [(v, (i,)) for i, v in enumerate(node.value)]
        else:
            return 1, 0
        if depth >= MAX_DEPTH:
            raise self.fail(f"YAML nested deeper than {MAX_DEPTH} levels (aliases expanded)", node, loc)
        size, height = 1, 0
        for child, sub in children:
            s, h = self.measure(child, depth + 1, loc + sub)
            size, height = size + s, max(height, h + 1)
            if size > MAX_NODES:
                raise self.fail(
                    f"YAML document expands to more than {MAX_NODES} nodes through its aliases (an alias bomb?); "
                    f"write the data out or use fewer aliases",
                    node,
                    loc,
                )
        return size, height

    def _key(self, key: yaml.Node) -> Any:
        """A scalar mapping key as it loads (str, int, float, bool, None, a date: hashable)."""
        return self.loader.construct_object(key)

    def _check_duplicates(self, node: yaml.MappingNode, loc: tuple) -> None:
        first: dict[Any, yaml.Node] = {}
        for k, _ in node.value:
            if k.tag == _MERGE_TAG or not isinstance(k, yaml.ScalarNode):
                continue
            key = self._key(k)
            if key in first:
                raise self.fail(
                    f"duplicate key {k.value!r} (first given on line {first[key].start_mark.line + 1}); "
                    f"give each key once",
                    k,
                    loc + (_name(k),),
                )
            first[key] = k


def _name(key: yaml.Node) -> str:
    """A mapping key as the key path writes it: a scalar's text as written."""
    return key.value if isinstance(key, yaml.ScalarNode) else "<complex key>"


def node_lines(node: yaml.Node, prefix: tuple = ()) -> dict:
    """The 1-based line of every key path (a tuple of keys and indices) in a composed YAML node tree."""
    out = {prefix: node.start_mark.line + 1}
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            key = k.value
            out[prefix + (key,)] = k.start_mark.line + 1
            for kk, ll in node_lines(v, prefix + (key,)).items():
                if kk != prefix + (key,):
                    out[kk] = ll
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            out.update(node_lines(v, prefix + (i,)))
    return out
