"""Rewrite references to funnelkit's moved modules (the `layers` branch's move).

Usage (from a checkout's root):  python docs/notes/layers_rewrite.py FILE...
Rewrites, in place, dotted module names (``funnelkit.library.io`` ->
``funnelkit.library.io``), file paths (``funnelkit/library/io.py`` ->
``funnelkit/library/io.py``) and ``from funnelkit import libio`` (to ``import funnelkit.library.io as libio``).  The data
string ``"funnelkit.library"`` (the HDF5 format name) is left alone.  Running
it twice changes nothing the second time.
"""

import re
import sys
from pathlib import Path

MOVES = {
    "arrays": "core.arrays",
    "errors": "core.errors",
    "limits": "core.limits",
    "choices": "core.choices",
    "polynomial": "core.polynomial",
    "executor": "core.executor",
    "integrate": "core.integrate",
    "config_section": "config.section",
    "config": "config.build",
    "online.settings": "config.flight",
    "yamltext": "config.yamltext",
    "numtext": "config.numtext",
    "library": "library.types",
    "libio": "library.io",
    "libschema": "library.schema",
    "libcheck": "library.check",
    "libfields": "library.fields",
    "summary": "library.summary",
    "shipped": "library.shipped",
    "outputs": "library.outputs",
    "montecarlo": "offline.verify",
    "figures": "plots.paper",
}

_NAMES = "|".join(re.escape(old) for old in sorted(MOVES, key=len, reverse=True))
# not followed by a word character or by ".<name>" that would already be new
_DOTTED = re.compile(r"(?<![\w.])funnelkit\.(" + _NAMES + r")(?![\w])")
_PATH = re.compile(r"funnelkit/(" + "|".join(
    re.escape(old.replace(".", "/")) for old in sorted(MOVES, key=len, reverse=True)) + r")\.py\b")
_FROM = re.compile(r"^(\s*)from funnelkit import (" + _NAMES + r")\b(.*)$", re.M)
_NEW = {new for new in MOVES.values()}


def _dotted(match: re.Match) -> str:
    old = match.group(1)
    text, end = match.string, match.end()
    if old == "library" and text[match.start() - 1: match.start()] in "\"'" \
            and text[end: end + 1] in "\"'":
        return match.group(0)  # the HDF5 format name, not a module
    for new in _NEW:  # already rewritten (funnelkit.config.build, ...)
        head, _, tail = new.partition(".")
        if old == head and text.startswith("." + tail, end) \
                and not re.match(r"\w", text[end + 1 + len(tail): end + 2 + len(tail)]):
            return match.group(0)
    return "funnelkit." + MOVES[old]


def _from(match: re.Match) -> str:
    indent, old, rest = match.groups()
    alias = rest if rest.strip().startswith("as ") else f" as {old}{rest}"
    return f"{indent}import funnelkit.{MOVES[old]}{alias}"


def rewrite(text: str) -> str:
    text = _FROM.sub(_from, text)
    text = _PATH.sub(lambda m: "funnelkit/" + MOVES[m.group(1).replace("/", ".")].replace(".", "/")
                     + ".py", text)
    return _DOTTED.sub(_dotted, text)


if __name__ == "__main__":
    for name in sys.argv[1:]:
        path = Path(name)
        old = path.read_text()
        new = rewrite(old)
        if new != old:
            path.write_text(new)
            print("rewrote", name)
