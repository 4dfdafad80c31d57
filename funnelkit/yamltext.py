"""Parsing YAML text, bounded: the one place funnelkit turns YAML into data.

``yaml.safe_load`` executes nothing, but it does follow aliases: ``&a [x, x]``
then ``&b [*a, *a]`` and so on doubles the expanded size per line (the
"billion laughs").  The composed node graph shares the aliased nodes, so it is
small; its expanded size is counted on that graph, with memoisation, and the
document is refused before anything walks the expansion.  Recursive aliases
(``&a [*a]``) and nesting too deep to compose are refused too.  Messages name
the source and never quote the document.
"""

from __future__ import annotations

from funnelkit.errors import ConfigError
from funnelkit.limits import MAX_YAML_CHARS, MAX_YAML_EXPANDED_CHARS, MAX_YAML_NODES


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


def load_yaml(text: str, where: str):
    """The data of YAML ``text`` (``None`` if empty); problems are ConfigErrors on ``where``."""
    import yaml

    if not isinstance(text, str):
        raise ConfigError(where, f"expected YAML text, found {type(text).__name__}")
    if len(text) > MAX_YAML_CHARS:
        raise ConfigError(
            where, f"expected at most {MAX_YAML_CHARS:,} characters of YAML, found {len(text):,}"
        )
    loader = yaml.SafeLoader(text)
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
        except (ValueError, TypeError, OverflowError):  # e.g. a timestamp with month 13
            raise ConfigError(where, "malformed YAML (a value cannot be read)") from None
        except RecursionError:
            raise ConfigError(where, "the YAML is nested too deeply") from None
    finally:
        loader.dispose()
