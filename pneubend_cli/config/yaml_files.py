"""Every YAML document the project reads (configs, plant fragments, `--set` values), parsed strictly.

PyYAML's safe loader, with what it lets through closed, each an error at its line: a key given twice in
one mapping; a key YAML reads as other than text (`null:`, `1:`, a list); aliases past `MAX_ALIASES` uses
or expanding past `MAX_EXPANDED_NODES` nodes or `MAX_DEPTH` levels (a "billion laughs"); numbers with `_`
or in base 60 (number_text), or too long to convert; characters YAML does not allow; binary data, dates,
sets and ordered maps. A file is at most `MAX_YAML_BYTES` of UTF-8 (text_files). Parsing also gives the
line of every key, by its path, for error messages.
"""

import copy
import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from pneubend_cli.core.errors import InputError
from pneubend_cli.core.number_text import number_problem
from pneubend_cli.core.text_files import line_and_column, read_text

# A config is a few KiB; this leaves room for any hand-written or generated one.
MAX_YAML_BYTES = 4 * 2**20
# Parsed documents kept per process (configs, fragments and --params files of one command).
PARSED_KEPT = 16
MAX_ALIASES = 1_000
MAX_EXPANDED_NODES = 200_000
MAX_DEPTH = 64  # nesting levels; a config has fewer than ten

_MERGE_TAG = "tag:yaml.org,2002:merge"
_TEXT_TAG = "tag:yaml.org,2002:str"


class YamlDocument(NamedTuple):
    data: Any  # None for an empty document
    key_lines: dict[tuple[str, ...], int]  # 1-based line of every mapping key and list item, by its path


def read_yaml(path: Path, what: str) -> YamlDocument:
    """Read and parse one YAML file, a `what` ("config", "plant fragment") for messages."""
    return parse_yaml(read_text(path, what, MAX_YAML_BYTES), str(path))


YamlReader = Callable[[Path, str], YamlDocument]


def read_once() -> YamlReader:
    """A `read_yaml` that reads each file once and then gives a fresh copy of its document: a study that
    layers each of its points over one config (a sweep) reads its files as they were when it started."""
    texts: dict[Path, str] = {}

    def read(path: Path, what: str) -> YamlDocument:
        if path not in texts:
            texts[path] = read_text(path, what, MAX_YAML_BYTES)
        return parse_yaml(texts[path], str(path))

    return read


def parse_yaml(text: str, source: str) -> YamlDocument:
    """Parse one YAML document; `source` (a path, or an option) starts every error message.

    A study reads its config once per point (a sweep of 100 points, a robust study of many plants): the
    pure-Python strict parse of a config takes about 50 ms, so each text is parsed once per process and
    every caller gets its own copy to layer and change.
    """
    document = _parsed(text, source)
    return YamlDocument(copy.deepcopy(document.data), dict(document.key_lines))


@functools.lru_cache(maxsize=PARSED_KEPT)
def _parsed(text: str, source: str) -> YamlDocument:
    try:
        loader = _StrictLoader(text)  # checks every character first
    except yaml.reader.ReaderError as exc:
        line, column = line_and_column(text, exc.position)
        raise InputError(
            f"{source}:{line}:{column}: invalid YAML: the character U+{exc.character:04X} is not allowed in YAML "
            "(a control character or a non-character); remove it"
        ) from None
    try:
        node = loader.get_single_node()
        if node is None:
            return YamlDocument(None, {})
        key_lines = _key_lines(node, source)
        return YamlDocument(loader.construct_document(node), key_lines)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(f"{where}: invalid YAML: {problem}") from None
    finally:
        loader.dispose()


class _StrictLoader(yaml.SafeLoader):
    """The safe loader, refusing duplicate keys and counting alias uses while it composes."""

    def __init__(self, stream: str):
        super().__init__(stream)
        self._alias_uses = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._alias_uses += 1
            if self._alias_uses > MAX_ALIASES:
                raise yaml.composer.ComposerError(
                    None,
                    None,
                    f"more than {MAX_ALIASES} alias uses; write the values out",
                    self.peek_event().start_mark,
                )
        return super().compose_node(parent, index)

    def compose_mapping_node(self, anchor):
        node = super().compose_mapping_node(anchor)
        first_line: dict[tuple[str, str], int] = {}
        for key_node, _ in node.value:
            if key_node.tag == _MERGE_TAG:
                merges = [k.start_mark.line + 1 for k, _ in node.value if k.tag == _MERGE_TAG]
                if len(merges) > 1:
                    raise yaml.composer.ComposerError(
                        None, None, f"merge key '<<' given twice in one mapping (lines {merges[0]} and {merges[1]}); "
                        "merge several with <<: [*a, *b]", key_node.start_mark
                    )  # fmt: skip
                continue
            line = key_node.start_mark.line + 1
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag != _TEXT_TAG:
                if isinstance(key_node, yaml.ScalarNode):
                    kind = key_node.tag.rpartition(":")[2]
                    problem = f"key {key_node.value!r} at line {line} is read as {kind}, not as a name; quote it"
                else:
                    kind = "list" if isinstance(key_node, yaml.SequenceNode) else "mapping"
                    problem = f"the key at line {line} is a {kind}, not a name"
                raise yaml.composer.ComposerError(None, None, problem, key_node.start_mark)
            key = (key_node.tag, key_node.value)
            if key in first_line:
                raise yaml.composer.ComposerError(
                    None,
                    None,
                    f"duplicate key {key_node.value!r} at line {line} (first at line {first_line[key]})",
                    key_node.start_mark,
                )
            first_line[key] = line
        return node


def _construct_number(loader: _StrictLoader, node: yaml.ScalarNode) -> int | float:
    """An int or float scalar, refused if YAML 1.1 reads it only thanks to `_` separators or base 60."""
    problem = number_problem(node.value)
    if problem:
        raise yaml.constructor.ConstructorError(None, None, problem, node.start_mark)
    try:
        if node.tag.endswith(":int"):
            return yaml.SafeLoader.construct_yaml_int(loader, node)
        return yaml.SafeLoader.construct_yaml_float(loader, node)
    except ValueError:  # `!!int 0.6`, or a whole number of more than 4300 digits, which Python refuses
        too_long = len(node.value) > 4300
        problem = (
            f"a number of {len(node.value)} characters is too long to be read"
            if too_long
            else (f"{node.value!r} is not a {'whole number' if node.tag.endswith(':int') else 'number'}")
        )
        raise yaml.constructor.ConstructorError(None, None, problem, node.start_mark) from None


_StrictLoader.add_constructor("tag:yaml.org,2002:int", _construct_number)
_StrictLoader.add_constructor("tag:yaml.org,2002:float", _construct_number)

# The safe loader's types beyond text, numbers, booleans, null, lists and mappings: no config value is
# one, and validation would see bytes, a set or a date (`name: 2024-01-01`) where it expects text.
_FOREIGN_TYPES = {"binary": "binary data", "timestamp": "a date", "set": "a set", "omap": "an ordered map",
                  "pairs": "a list of pairs"}  # fmt: skip


def _refuse_foreign(loader: _StrictLoader, node: yaml.Node) -> None:
    kind = _FOREIGN_TYPES[node.tag.rpartition(":")[2]]
    raise yaml.constructor.ConstructorError(
        None, None, f"{kind} ({node.tag.replace('tag:yaml.org,2002:', '!!')}) is not a config value; quote it "
        "to mean the text", node.start_mark
    )  # fmt: skip


for _name in _FOREIGN_TYPES:
    _StrictLoader.add_constructor(f"tag:yaml.org,2002:{_name}", _refuse_foreign)


def _key_lines(root: yaml.Node, source: str) -> dict[tuple[str, ...], int]:
    """Line of every key and list item by its path, visiting the document as expanded, boundedly."""
    lines: dict[tuple[str, ...], int] = {}
    visited = 0
    stack: list[tuple[yaml.Node, tuple[str, ...]]] = [(root, ())]
    while stack:
        node, prefix = stack.pop()
        visited += 1
        if visited > MAX_EXPANDED_NODES:
            raise InputError(
                f"{source}: aliases expand the document to more than {MAX_EXPANDED_NODES} nodes "
                "(nested aliases); write the values out"
            )
        if len(prefix) > MAX_DEPTH:
            raise InputError(
                f"{source}:{node.start_mark.line + 1}: nested more than {MAX_DEPTH} levels deep (a recursive alias?)"
            )
        if isinstance(node, yaml.MappingNode):
            children = [((*prefix, str(k.value)), k, v) for k, v in node.value]
        elif isinstance(node, yaml.SequenceNode):
            children = [((*prefix, str(i)), item, item) for i, item in enumerate(node.value)]
        else:
            continue
        for path, marked, value in children:
            lines.setdefault(path, marked.start_mark.line + 1)
            stack.append((value, path))
    return lines
