"""Load a robot.yaml into a SourceDoc: plain data plus the source position of every key.

This is the only stage that reads files. It never constructs a Python object from a tag:
libyaml composes a node tree (fast, and it keeps line/column marks) and ``_Builder`` turns
nodes into dict/list/str/int/float/bool/None itself, resolving plain scalars as YAML 1.2's
core schema does. That one walk also enforces the limits: duplicate keys, unknown tags,
YAML 1.1 booleans, alias expansion (billion laughs) and nesting depth, all reported in one
pass. The robot's MJCF text is read here too so later stages stay pure.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode
from yaml.resolver import BaseResolver

from openral_cfg.diagnostics import Diagnostic, diag

MAX_FILE_BYTES = 1024 * 1024
MAX_MJCF_BYTES = 16 * 1024 * 1024
# Nodes visited while expanding aliases. Real descriptions use none; 10k keeps a
# billion-laughs file to a few milliseconds.
MAX_ALIAS_NODES = 10_000
MAX_DEPTH = 64

PathKey = tuple[str | int, ...]
Position = tuple[int, int]

_TAG = "tag:yaml.org,2002:"
_PLAIN = "!openral/plain"  # sentinel tag: a plain scalar that we resolve ourselves
_YAML11_BOOLS = frozenset({"y", "yes", "n", "no", "on", "off"})
_NULLS = frozenset({"", "~", "null", "Null", "NULL"})
_TRUE = frozenset({"true", "True", "TRUE"})
_FALSE = frozenset({"false", "False", "FALSE"})
_WORDS: dict[str, bool | None] = {
    **dict.fromkeys(_NULLS),
    **dict.fromkeys(_TRUE, True),
    **dict.fromkeys(_FALSE, False),
}
_NUMBER_START = frozenset("0123456789+-.")
_INT = re.compile(r"[-+]?[0-9]+")
_OCT = re.compile(r"0o[0-7]+")
_HEX = re.compile(r"0x[0-9a-fA-F]+")
_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?")
_INF = re.compile(r"[-+]?\.(inf|Inf|INF)")
_NAN = re.compile(r"\.(nan|NaN|NAN)")


@dataclass(frozen=True)
class SourceDoc:
    """Parsed robot.yaml. ``positions`` maps a data path such as ``("sensors", 0,
    "frame_id")`` to the 1-based (line, col) of that key (or list item); ``()`` is the
    document's top-level mapping. ``data`` may be shared by docs of identical files:
    treat it as read-only."""

    path: Path
    display: str
    data: dict[str, Any]
    positions: Mapping[PathKey, Position]
    mjcf_path: Path | None = None
    mjcf_text: str | None = None
    sha256: str = ""  # of the robot.yaml bytes: equal files validate once (validate.py)

    def pos(self, key: PathKey) -> Position:
        """Position of ``key``, or of its nearest recorded parent."""
        for n in range(len(key), -1, -1):
            found = self.positions.get(key[:n])
            if found is not None:
                return found
        return (1, 1)

    def at(self, key: PathKey) -> dict[str, Any]:
        """Keyword arguments for ``diag`` that place a finding at ``key``."""
        line, col = self.pos(key)
        return {"path": self.display, "line": line, "col": col}


@dataclass(frozen=True)
class LoadResult:
    """``doc`` is None when the YAML could not be turned into trustworthy data; MJCF
    problems (OR316) keep the doc, since the description itself may still be checked."""

    doc: SourceDoc | None
    diagnostics: tuple[Diagnostic, ...] = ()


class _Resolver(BaseResolver):
    """Resolve nothing implicitly: tag plain scalars with a sentinel so the builder can
    apply YAML 1.2 rules and still tell ``on`` from ``"on"``."""

    def resolve(self, kind: type, value: Any, implicit: Any) -> str:
        if kind is ScalarNode:
            return _PLAIN if implicit[0] else _TAG + "str"
        return _TAG + ("seq" if kind is SequenceNode else "map")

    # Path-based resolvers are unused; skipping their bookkeeping saves a call per node.
    def descend_resolver(self, current_node: Any, current_index: Any) -> None:
        pass

    def ascend_resolver(self) -> None:
        pass


def _parser_class() -> type:
    try:
        from yaml._yaml import CParser  # libyaml: ~10x faster, same node tree and marks
    except ImportError:  # pragma: no cover - pure-Python fallback
        CParser = None
    if CParser is not None:

        class _CLoader(CParser, _Resolver):  # type: ignore[misc, valid-type]
            def __init__(self, stream: str) -> None:
                CParser.__init__(self, stream)
                _Resolver.__init__(self)

        return _CLoader

    from yaml.composer import Composer
    from yaml.parser import Parser
    from yaml.reader import Reader
    from yaml.scanner import Scanner

    class _PyLoader(Reader, Scanner, Parser, Composer, _Resolver):  # type: ignore[misc]
        def __init__(self, stream: str) -> None:
            Reader.__init__(self, stream)
            Scanner.__init__(self)
            Parser.__init__(self)
            Composer.__init__(self)
            _Resolver.__init__(self)

    return _PyLoader


_Loader = _parser_class()


class _Abort(Exception):
    """Stops the walk: the file is beyond a limit and nothing more can be trusted."""


def _mark(node: Node) -> Position:
    return (node.start_mark.line + 1, node.start_mark.column + 1)


MAX_NUMBER_CHARS = 400


def resolve_plain(text: str) -> Any:
    """A plain scalar under YAML 1.2's core schema (so ``on`` stays a string)."""
    if text in _WORDS:
        return _WORDS[text]
    # Every number starts with a digit, a sign or a dot; most scalars are names.
    if text[0] not in _NUMBER_START:
        return text
    # Python refuses int() of more than 4300 digits; no field wants such a number, so it
    # reads as infinite and the field's bound reports it (OR204), never a traceback.
    if len(text) > MAX_NUMBER_CHARS and text[0] in _NUMBER_START:
        return float("-inf") if text.startswith("-") else float("inf")
    if _INT.fullmatch(text):
        return int(text)
    if _OCT.fullmatch(text):
        return int(text[2:], 8)
    if _HEX.fullmatch(text):
        return int(text[2:], 16)
    if _FLOAT.fullmatch(text):
        return float(text)
    if _INF.fullmatch(text):
        return float("-inf") if text.startswith("-") else float("inf")
    if _NAN.fullmatch(text):
        return float("nan")
    return text


_EXPLICIT_SCALARS: dict[str, type | None] = {
    _TAG + "int": int,
    _TAG + "float": float,
    _TAG + "bool": bool,
    _TAG + "null": type(None),
}


@dataclass
class _Builder:
    display: str
    positions: dict[PathKey, Position] = field(default_factory=dict)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    expanded: int = 0
    # The last mapping key met outside any alias: aliases lose their own position in the
    # node tree, so limit findings point at the key whose value expands them.
    _where: Position = (1, 1)
    _seen: set[int] = field(default_factory=set)
    _stack: set[int] = field(default_factory=set)

    def report(self, code: str, message: str, pos: Position, hint: str | None = None) -> None:
        self.diagnostics.append(
            diag(code, message, path=self.display, line=pos[0], col=pos[1], hint=hint)
        )

    def build(self, node: Node, path: PathKey, depth: int, in_alias: bool) -> Any:
        if type(node) is ScalarNode:
            # A scalar contains nothing, so it cannot multiply an expansion or close a
            # loop: only collections need the alias bookkeeping below.
            if in_alias:
                self._count_expansion()
            return self._scalar(node)
        nid = id(node)
        if nid in self._stack:
            self.report("OR108", "an alias refers to a node that contains it", self._where)
            raise _Abort
        # A node object met twice is an alias; everything under it counts as expansion.
        in_alias = in_alias or nid in self._seen
        if in_alias:
            self._count_expansion()
        if depth > MAX_DEPTH:
            self.report("OR112", f"nesting deeper than {MAX_DEPTH} levels", _mark(node))
            raise _Abort
        self._seen.add(nid)
        self._stack.add(nid)
        try:
            return self._collection(node, path, depth, in_alias)
        finally:
            self._stack.discard(nid)

    def _count_expansion(self) -> None:
        self.expanded += 1
        if self.expanded > MAX_ALIAS_NODES:
            self.report(
                "OR108",
                f"alias expansion visits more than {MAX_ALIAS_NODES} nodes",
                self._where,
                hint="robot.yaml needs no anchors or aliases; write the values out",
            )
            raise _Abort

    def _collection(self, node: Node, path: PathKey, depth: int, in_alias: bool) -> Any:
        expected = _TAG + ("seq" if isinstance(node, SequenceNode) else "map")
        if node.tag != expected:
            self._unsafe(node)
            return None
        if isinstance(node, SequenceNode):
            items = []
            for i, item in enumerate(node.value):
                self.positions.setdefault((*path, i), _mark(item))
                items.append(self.build(item, (*path, i), depth + 1, in_alias))
            return items
        return self._mapping(node, path, depth, in_alias)

    def _mapping(
        self, node: MappingNode, path: PathKey, depth: int, in_alias: bool
    ) -> dict[str, Any]:
        out: dict[str, Any] = {}
        first_seen: dict[str, Position] = {}
        for knode, vnode in node.value:
            key = self._key(knode)
            if key is None:
                continue
            kpos = _mark(knode)
            if key in first_seen:
                line = first_seen[key][0]
                self.report(
                    "OR106",
                    f"duplicate key '{key}'",
                    kpos,
                    hint=f"'{key}' is first set on line {line}; keep one",
                )
                continue
            first_seen[key] = kpos
            self.positions.setdefault((*path, key), kpos)
            if not in_alias:
                self._where = kpos
            out[key] = self.build(vnode, (*path, key), depth + 1, in_alias)
        return out

    def _key(self, knode: Node) -> str | None:
        if not isinstance(knode, ScalarNode):
            self.report("OR104", "a mapping key must be a plain scalar", _mark(knode))
            return None
        if knode.tag not in (_PLAIN, _TAG + "str"):
            self._unsafe(knode)
            return None
        if knode.tag == _PLAIN and len(knode.value) <= 3:
            self._check_yaml11(knode)
        # Keys stay text: field names and joint names, never numbers or booleans.
        return str(knode.value)

    def _scalar(self, node: ScalarNode) -> Any:
        if node.tag == _PLAIN:
            if len(node.value) <= 3:  # y/n/no/on/yes/off: the only YAML 1.1 boolean words
                self._check_yaml11(node)
            return resolve_plain(node.value)
        if node.tag == _TAG + "str":
            return node.value
        wanted = _EXPLICIT_SCALARS.get(node.tag)
        if wanted is None:
            self._unsafe(node)
            return None
        value = resolve_plain(node.value)
        # !!float 1 is a float; otherwise an explicit standard tag must match the text.
        if wanted is float and type(value) is int:
            return float(value)
        if type(value) is not wanted:
            self.report(
                "OR107",
                f"'{node.value}' is not a valid {node.tag[len(_TAG) :]}",
                _mark(node),
                hint="drop the tag and write the value plainly",
            )
            return None
        return value

    def _check_yaml11(self, node: ScalarNode) -> None:
        if node.value.lower() in _YAML11_BOOLS:
            self.report(
                "OR109",
                f"'{node.value}' is a boolean in YAML 1.1 and text in YAML 1.2",
                _mark(node),
                hint=f"quote it ('\"{node.value}\"') if you mean text; write true/false "
                "for a boolean",
            )

    def _unsafe(self, node: Node) -> None:
        tag = node.tag.replace(_TAG, "!!")
        self.report(
            "OR107",
            f"tag '{tag}' is not plain data; it is never constructed",
            _mark(node),
            hint="robot.yaml holds only mappings, lists, strings and numbers",
        )


def _syntax_error(display: str, err: yaml.YAMLError) -> Diagnostic:
    mark = getattr(err, "problem_mark", None) or getattr(err, "context_mark", None)
    problem = getattr(err, "problem", None) or str(err)
    context = getattr(err, "context", None)
    message = f"{problem} ({context})" if context else str(problem)
    line, col = (mark.line + 1, mark.column + 1) if mark is not None else (0, 0)
    return diag("OR104", message, path=display, line=line, col=col)


def _compose(text: str, display: str) -> tuple[Node | None, list[Diagnostic]]:
    """Compose the first document; a second document is OR111."""
    diagnostics: list[Diagnostic] = []
    loader = _Loader(text)
    try:
        root = loader.get_node() if loader.check_node() else None
        if loader.check_node():
            extra = loader.get_node()
            pos = _mark(extra) if extra is not None else (0, 0)
            diagnostics.append(
                diag(
                    "OR111",
                    "the file holds more than one YAML document",
                    path=display,
                    line=pos[0],
                    col=pos[1],
                    hint="remove the '---' and what follows",
                )
            )
    except yaml.YAMLError as err:
        return None, [*diagnostics, _syntax_error(display, err)]
    finally:
        loader.dispose()
    return root, diagnostics


def _decode(raw: bytes, display: str) -> tuple[str | None, list[Diagnostic]]:
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        head = raw[: err.start]
        line = head.count(b"\n") + 1
        col = err.start - (head.rfind(b"\n") + 1) + 1
        return None, [
            diag(
                "OR102",
                f"byte 0x{raw[err.start]:02x} is not valid UTF-8",
                path=display,
                line=line,
                col=col,
                hint="save the file as UTF-8",
            )
        ]
    return text.removeprefix("\ufeff"), []


def _read_bytes(path: Path, display: str, limit: int) -> tuple[bytes | None, list[Diagnostic]]:
    try:
        if not path.is_file():
            what = "is a directory, not a file" if path.is_dir() else "does not exist"
            return None, [diag("OR110", f"{display} {what}", path=display)]
        # Check the size before reading, then read at most limit+1 bytes in case the
        # file grows (or is a device) between the two calls.
        if path.stat().st_size > limit:
            return None, [_too_large(display, limit)]
        with path.open("rb") as handle:
            raw = handle.read(limit + 1)
    except OSError as err:
        return None, [diag("OR110", f"cannot read {display}: {err.strerror}", path=display)]
    if len(raw) > limit:
        return None, [_too_large(display, limit)]
    return raw, []


def _too_large(display: str, limit: int) -> Diagnostic:
    return diag(
        "OR101",
        f"file is larger than {limit // 1024} KiB",
        path=display,
        hint="a robot.yaml is a few KiB; is this the right file?",
    )


@dataclass(frozen=True)
class _Parsed:
    """The path-independent outcome of parsing some bytes (diagnostics have path "")."""

    data: dict[str, Any] | None
    positions: Mapping[PathKey, Position]
    problems: tuple[Diagnostic, ...]


# Parses by sha256 of the file's bytes: identical copies of a description (a fleet of one
# robot) parse once. Entries are small; the bound keeps a huge tree walk from growing it.
_PARSED: dict[str, _Parsed] = {}
_PARSED_MAX = 1024


def _parse(raw: bytes) -> _Parsed:
    text, problems = _decode(raw, "")
    if text is None:
        return _Parsed(None, {}, tuple(problems))
    root, problems = _compose(text, "")
    if root is None or (isinstance(root, ScalarNode) and root.tag == _PLAIN and root.value == ""):
        if not problems:
            problems = [
                diag(
                    "OR103",
                    "the file holds no YAML content",
                    path="",
                    hint="start from robots/<name>/robot.yaml of a shipped robot",
                )
            ]
        return _Parsed(None, {}, tuple(problems))
    builder = _Builder("")
    builder.positions[()] = _mark(root)
    try:
        data = builder.build(root, (), 0, False)
    except _Abort:
        data = None
    problems.extend(builder.diagnostics)
    if not problems and not isinstance(data, dict):
        line, col = _mark(root)
        problems.append(
            diag(
                "OR105",
                "the top level must be a mapping of fields",
                path="",
                line=line,
                col=col,
                hint="start with 'schema_version: 1'",
            )
        )
    if problems or not isinstance(data, dict):
        return _Parsed(None, builder.positions, tuple(problems))
    return _Parsed(data, builder.positions, ())


def load(path: Path, display: str | None = None) -> LoadResult:
    """Read and parse one robot.yaml (and its MJCF text). Never raises on bad input.
    ``display`` is the path shown in diagnostics (default: ``str(path)``)."""
    shown = display if display is not None else str(path)
    raw, problems = _read_bytes(path, shown, MAX_FILE_BYTES)
    if raw is None:
        return LoadResult(None, tuple(problems))
    key = hashlib.sha256(raw).hexdigest()
    parsed = _PARSED.get(key)
    if parsed is None:
        parsed = _parse(raw)
        if len(_PARSED) < _PARSED_MAX:
            _PARSED[key] = parsed
    if parsed.data is None:
        return LoadResult(
            None, tuple(d.model_copy(update={"path": shown}) for d in parsed.problems)
        )
    doc = SourceDoc(
        path=path, display=shown, data=parsed.data, positions=parsed.positions, sha256=key
    )
    return _with_mjcf(doc)


def _with_mjcf(doc: SourceDoc) -> LoadResult:
    """Attach the MJCF text named by ``sim.mjcf`` when that path is safe to read."""
    sim = doc.data.get("sim")
    rel = sim.get("mjcf") if isinstance(sim, dict) else None
    if not isinstance(rel, str) or not _plain_relative(rel) or "\0" in rel:
        return LoadResult(doc)  # absent, or validate reports the unsafe path (OR207)
    where = doc.at(("sim", "mjcf"))
    folder = doc.path.parent.resolve()
    target = (folder / rel).resolve()
    if not target.is_relative_to(folder):
        return LoadResult(
            doc,
            (diag("OR316", f"sim.mjcf '{rel}' leaves the robot's folder through a link", **where),),
        )
    raw, problems = _read_bytes(target, rel, MAX_MJCF_BYTES)
    text = None
    if raw is not None:
        text, problems = _decode(raw, rel)
    if text is None:
        reason = problems[0].message if problems else "cannot be read"
        return LoadResult(
            doc,
            (
                diag(
                    "OR316",
                    f"MJCF {reason}",
                    **where,
                    hint="sim.mjcf is relative to the robot.yaml's folder",
                ),
            ),
        )
    return LoadResult(dataclasses.replace(doc, mjcf_path=target, mjcf_text=text))


def _plain_relative(rel: str) -> bool:
    parts = rel.replace("\\", "/").split("/")
    return bool(rel) and not rel.startswith(("/", "\\")) and ":" not in rel and ".." not in parts
