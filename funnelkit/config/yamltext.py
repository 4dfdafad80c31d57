"""Parsing YAML text, bounded: the one place funnelkit turns YAML into data.

``yaml.safe_load`` executes nothing, but it does follow aliases: ``&a [x, x]``
then ``&b [*a, *a]`` and so on doubles the expanded size per line (the
"billion laughs").  The composed node graph shares the aliased nodes, so it is
small; its expanded size is counted on that graph, with memoisation, and the
document is refused before anything walks the expansion.  Recursive aliases
(``&a [*a]``) and nesting too deep to compose are refused too.  A key that
appears twice in one mapping (``samples: 11`` and, further down, ``samples:
40``) is refused rather than letting the second silently win; keys are compared
as the values they construct (``1`` and ``0x1`` are the same key), and keys
merged in with ``<<: *base`` may still be overridden.  Messages name the source
and never quote the document.
"""

from __future__ import annotations

import functools

from funnelkit.core.errors import ConfigError, shown
from funnelkit.core.limits import MAX_YAML_CHARS, MAX_YAML_EXPANDED_CHARS, MAX_YAML_NODES


def _children(node) -> list:
    import yaml

    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [part for pair in node.value for part in pair]
    return []


def _check_expansion(root, where: str) -> None:
    """Refuse a node graph whose alias expansion exceeds the limits (or is infinite)."""
    import yaml

    sizes: dict[int, tuple[int, int]] = {}  # id(node) -> (nodes, scalar characters) expanded
    expanding: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            expanding.discard(key)
            nodes, chars = 1, len(node.value) if isinstance(node, yaml.ScalarNode) else 0
            for child in _children(node):
                n, c = sizes[id(child)]
                nodes, chars = nodes + n, chars + c
            if nodes > MAX_YAML_NODES or chars > MAX_YAML_EXPANDED_CHARS:
                raise ConfigError(
                    where,
                    f"the YAML expands (through its aliases, *name) to more than "
                    f"{MAX_YAML_NODES:,} nodes or {MAX_YAML_EXPANDED_CHARS:,} characters; refused",
                )
            sizes[key] = (nodes, chars)
            continue
        if key in sizes:
            continue
        if key in expanding:
            raise ConfigError(where, "the YAML holds a recursive alias (a node inside itself)")
        expanding.add(key)
        stack.append((node, True))
        stack.extend((child, False) for child in _children(node) if id(child) not in sizes)


class _DuplicateKey(Exception):
    def __init__(self, key, first_line: int, second_line: int):
        super().__init__(key, first_line, second_line)
        self.key, self.first_line, self.second_line = key, first_line, second_line


_MERGE_TAG = "tag:yaml.org,2002:merge"


def _refuse_duplicate_keys(constructor, node) -> None:
    """Raise _DuplicateKey for the first key of mapping ``node`` that appears twice."""
    seen: dict = {}  # key -> its 1-based line
    for key_node, _ in node.value:
        if key_node.tag == _MERGE_TAG:
            key = "<<"  # merged keys may be overridden, but not merged twice
        else:
            key = constructor.construct_object(key_node, deep=True)
        try:
            first = seen.get(key)
        except TypeError:  # an unhashable key: the constructor refuses it itself
            continue
        line = key_node.start_mark.line + 1
        if first is not None:
            raise _DuplicateKey(key, first, line)
        seen[key] = line


@functools.lru_cache(maxsize=1)
def _loader_class():
    import yaml

    class StrictSafeLoader(yaml.SafeLoader):
        """``yaml.SafeLoader`` that refuses a key appearing twice in one mapping."""

        def construct_mapping(self, node, deep=False):
            _refuse_duplicate_keys(self, node)
            return super().construct_mapping(node, deep=deep)

    return StrictSafeLoader


def load_yaml(text: str, where: str):
    """The data of YAML ``text`` (``None`` if empty); problems are ConfigErrors on ``where``."""
    import yaml

    if not isinstance(text, str):
        raise ConfigError(where, f"expected YAML text, found {type(text).__name__}")
    if len(text) > MAX_YAML_CHARS:
        raise ConfigError(
            where, f"expected at most {MAX_YAML_CHARS:,} characters of YAML, found {len(text):,}"
        )
    loader = _loader_class()(text)
    try:
        try:
            node = loader.get_single_node()
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            at = f" at line {mark.line + 1}" if mark is not None else ""
            raise ConfigError(where, f"malformed YAML{at}") from None
        except RecursionError:
            raise ConfigError(where, "the YAML is nested too deeply") from None
        if node is None:
            return None
        _check_expansion(node, where)
        try:
            return loader.construct_document(node)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            at = f" at line {mark.line + 1}" if mark is not None else ""
            raise ConfigError(where, f"malformed YAML{at} ({getattr(exc, 'problem', '')})") \
                from None
        except _DuplicateKey as dup:
            raise ConfigError(where, f"key {shown(dup.key)} appears twice in one mapping (lines "
                              f"{dup.first_line} and {dup.second_line}); keep one") from None
        except (ValueError, TypeError, OverflowError):  # e.g. a timestamp with month 13
            raise ConfigError(where, "malformed YAML (a value cannot be read)") from None
        except RecursionError:
            raise ConfigError(where, "the YAML is nested too deeply") from None
    finally:
        loader.dispose()
