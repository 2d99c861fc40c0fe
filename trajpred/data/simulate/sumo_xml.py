"""Small helpers to emit SUMO plain-XML inputs and read back a built network."""
from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping
from pathlib import Path
from xml.sax.saxutils import quoteattr


def element(tag: str, attrs: Mapping[str, object], children: Iterable[str] = ()) -> str:
    """One XML element as text; attribute order is kept (deterministic files)."""
    attr = " ".join(f"{k}={quoteattr(_fmt(v))}" for k, v in attrs.items())
    kids = list(children)
    if not kids:
        return f"<{tag} {attr}/>"
    return f"<{tag} {attr}>" + "".join(kids) + f"</{tag}>"


def _fmt(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        # Rounded so that values computed from a seed print the same everywhere.
        return repr(round(value, 6))
    return str(value)


def write_document(path: Path, root: str, items: Iterable[str]) -> Path:
    """Write ``<root>items...</root>`` to ``path``."""
    path.write_text(f"<{root}>\n" + "\n".join(items) + f"\n</{root}>\n", encoding="utf-8")
    return path


def lane_shapes(net_file: Path) -> dict[str, tuple[float, list[tuple[float, float]]]]:
    """Normal (non-internal) lanes of a ``.net.xml``: lane id -> (width, shape points)."""
    out: dict[str, tuple[float, list[tuple[float, float]]]] = {}
    for _, elem in ET.iterparse(net_file, events=("end",)):
        if elem.tag != "edge" or elem.get("function") == "internal":
            continue
        for lane in elem.findall("lane"):
            pts = [tuple(float(c) for c in p.split(",")[:2]) for p in lane.get("shape", "").split()]
            out[lane.get("id", "")] = (float(lane.get("width", "3.2")), pts)  # type: ignore[misc]
    return out
