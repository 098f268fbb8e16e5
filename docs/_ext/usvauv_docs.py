"""Sphinx extension of the usvauv-mj docs: tables generated from the code at build time.

A page holds a marker comment, which is replaced by Markdown before MyST parses the page:

- ``<!-- generated: observation-layout -->``: the observation vectors index by index
  (:func:`usvauv_mj.suite.observations.observation_layout`);
- ``<!-- generated: mcap-topics -->``: every MCAP topic with its schema, and
  ``<!-- generated: mcap-fields -->`` every field of every schema
  (:mod:`usvauv_mj.logging.schemas`).

So these tables cannot drift from the code.
"""

from __future__ import annotations

import re

MARKER = re.compile(r"<!-- generated: ([a-z-]+) -->")


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def observation_layout_md() -> str:
    from usvauv_mj.suite.observations import observation_layout
    from usvauv_mj.suite.usv_auv import state_dim

    out = []
    for n in (1, 2, 3, 4):
        feats = observation_layout("state", n)
        assert len(feats) == state_dim(n)
        out.append(f"**`state`, N = {n}** (width {len(feats)}):\n")
        out.append("| index | name | unit | meaning |\n|---|---|---|---|")
        out += [f"| {i} | `{f.name}` | {_cell(f.unit)} | {_cell(f.meaning)} |"
                for i, f in enumerate(feats)]
        out.append("")
    feats = observation_layout("team")
    out.append(f"**`team`, any N** (width {len(feats)}):\n")
    out.append("| index | name | unit | meaning |\n|---|---|---|---|")
    out += [f"| {i} | `{f.name}` | {_cell(f.unit)} | {_cell(f.meaning)} |"
            for i, f in enumerate(feats)]
    out.append("")
    return "\n".join(out)


def _type(schema: dict) -> str:
    if "oneOf" in schema:
        if all("const" in s for s in schema["oneOf"]):
            return "enum " + ", ".join(f"{s['const']} = {s['title']}" for s in schema["oneOf"])
        return " or ".join(_type(s) for s in schema["oneOf"])
    t = schema.get("type", "object")
    if isinstance(t, list):
        t = " or ".join(t)
    if t == "array":
        n = schema.get("minItems")
        inner = _type(schema["items"])
        return f"array[{n}] of {inner}" if n is not None else f"array of {inner}"
    if t == "object" and schema.get("title"):
        return f"`{schema['title']}`"
    return t


def _fields(schema: dict, prefix: str = "") -> list[tuple[str, str, str]]:
    """(dotted field, type, description) rows; nested anonymous objects are flattened."""
    rows = []
    for name, sub in schema.get("properties", {}).items():
        path = f"{prefix}{name}"
        rows.append((path, _type(sub), sub.get("description", "")))
        inner = sub
        while inner.get("type") == "array":
            inner = inner["items"]
            path += "[]"
        if inner.get("type") == "object" and not inner.get("title") and inner.get("properties"):
            rows += _fields(inner, path + ".")
    return rows


def mcap_topics_md() -> str:
    from usvauv_mj.logging.schemas import ALL_SCHEMAS, TOPICS

    out = ["| topic | schema | what |", "|---|---|---|"]
    for topic, name in TOPICS.items():
        out.append(f"| `{topic}` | [`{name}`](#{_anchor(name)}) | "
                   f"{_cell(ALL_SCHEMAS[name].get('description', ''))} |")
    return "\n".join(out) + "\n"


def _anchor(name: str) -> str:
    return "schema-" + name.replace(".", "-").lower()


def mcap_fields_md() -> str:
    from usvauv_mj.logging.schemas import ALL_SCHEMAS, FOXGLOVE_SCHEMAS, TOPICS

    out = []
    for name, schema in ALL_SCHEMAS.items():
        topics = ", ".join(f"`{t}`" for t, s in TOPICS.items() if s == name)
        out.append(f"({_anchor(name)})=\n### `{name}`\n")
        origin = ("Foxglove's well-known schema (its field names)" if name in FOXGLOVE_SCHEMAS
                  else "the project's own schema (SI units)")
        out.append(f"{_cell(schema.get('description', ''))}. Topics: {topics}; "
                   f"{origin}.\n")
        out.append("| field | type | meaning |\n|---|---|---|")
        out += [f"| `{f}` | {_cell(t)} | {_cell(d)} |" for f, t, d in _fields(schema)]
        out.append("")
    return "\n".join(out)


GENERATORS = {
    "observation-layout": observation_layout_md,
    "mcap-topics": mcap_topics_md,
    "mcap-fields": mcap_fields_md,
}


def _source_read(app, docname: str, source: list[str]) -> None:
    def replace(m: re.Match) -> str:
        key = m.group(1)
        if key not in GENERATORS:
            raise ValueError(f"{docname}: unknown generated table {key!r}; known: "
                             f"{', '.join(GENERATORS)}")
        return GENERATORS[key]()

    source[0] = MARKER.sub(replace, source[0])


def setup(app):
    app.connect("source-read", _source_read)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
