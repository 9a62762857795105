"""What an MJCF may ask of the machine before MuJoCo ever sees it.

MuJoCo compiles whatever it is given: a 60000² builtin texture (21 GB), nested
``<replicate>`` blocks (millions of geoms), or a texture/mesh/include that reads any file
on disk. Our robots are single-file models built from primitives, so the guard refuses
every file reference and bounds the few elements that multiply work. It reads the XML
with the standard library (no entity expansion: a DOCTYPE is refused), and both lint and
the runtime call it, on the very text each then compiles.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

MAX_TEXTURE_SIDE = 4096  # pixels per builtin texture side
MAX_REPLICATED = 10_000  # copies one nesting of <replicate> may produce
MAX_ELEMENTS = 20_000  # elements in the whole file


def mjcf_problems(text: str) -> list[str]:
    """Why this MJCF text must not be compiled (empty when it may)."""
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        return ["a DOCTYPE or entity declaration is not allowed in an MJCF"]
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        return [f"not well-formed XML: {err}"]
    problems: list[str] = []
    count = 0
    for element in root.iter():
        count += 1
        tag = element.tag if isinstance(element.tag, str) else ""
        if tag == "include":
            problems.append("<include> reads another file: a robot's MJCF is one file")
        files = [a for a in element.attrib if a.lower().startswith("file")]
        if files:
            problems.append(f"<{tag} {' '.join(files)}> reads files: a robot's MJCF is one "
                            "file built from primitives")
        if tag in ("texture", "hfield"):
            problems += _too_big(element, tag)
    if count > MAX_ELEMENTS:
        problems.append(f"{count} elements (limit {MAX_ELEMENTS})")
    problems += _replication(root)
    return problems


def _too_big(element: ET.Element, tag: str) -> list[str]:
    sides = []
    for key in ("width", "height", "nrow", "ncol"):
        try:
            sides.append(float(element.get(key, "0")))
        except ValueError:
            return [f"<{tag} {key}> is not a number"]
    if any(not math.isfinite(v) or v > MAX_TEXTURE_SIDE for v in sides):
        return [f"<{tag}> larger than {MAX_TEXTURE_SIDE} per side"]
    return []


def _replication(root: ET.Element) -> list[str]:
    """The largest product of nested <replicate count=...> along any path."""

    def walk(element: ET.Element, factor: float) -> float:
        if element.tag == "replicate":
            try:
                factor *= max(float(element.get("count", "1")), 1.0)
            except ValueError:
                return math.inf
        return max([factor, *(walk(child, factor) for child in element)])

    worst = walk(root, 1.0)
    if worst > MAX_REPLICATED:
        return [f"<replicate> blocks make {worst:.0f} copies (limit {MAX_REPLICATED})"]
    return []
