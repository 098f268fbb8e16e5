"""Sphinx extension of the usvauv-mj docs: tables generated from the code at build time.

A page holds a marker comment, which is replaced by Markdown before MyST parses the page:

- ``<!-- generated: observation-layout -->``: the observation vectors index by index
  (:func:`usvauv_mj.suite.observations.observation_layout`), and
  ``<!-- generated: usv-observation-layout -->`` the USV agent's;
- ``<!-- generated: global-state-layout -->``: the global state index by index
  (:func:`usvauv_mj.suite.global_state.state_layout`);
- ``<!-- generated: interface-layouts -->``: each interface's observation vector for each
  ``observation=`` choice (:func:`usvauv_mj.wrappers.observation_layout`);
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


def _layout_table(layout) -> list[str]:
    """Rows of a layout: index, name, unit, meaning (``layout.rows()`` and its features)."""
    out = ["| index | name | unit | meaning |", "|---|---|---|---|"]
    for (name, unit, where), f in zip(layout.rows(), layout, strict=True):
        out.append(f"| {where.start} | `{name}` | {_cell(unit)} | {_cell(f.meaning)} |")
    return out + [""]


def observation_layout_md() -> str:
    from usvauv_mj.suite.observations import observation_layout
    from usvauv_mj.suite.usv_auv import state_dim

    out = []
    for n in (1, 2, 3, 4):
        layout = observation_layout("state", n)
        assert layout.width == state_dim(n)
        out.append(f"**`state`, N = {n}** (width {layout.width}):\n")
        out += _layout_table(layout)
    layout = observation_layout("team")
    out.append(f"**`team`, any N** (width {layout.width}):\n")
    out += _layout_table(layout)
    return "\n".join(out)


def usv_observation_layout_md() -> str:
    from usvauv_mj.suite.observations import observation_layout

    layout = observation_layout("usv")
    return f"**`usv`, any N** (width {layout.width}):\n\n" + "\n".join(_layout_table(layout))


def global_state_layout_md() -> str:
    """The task's, AUV 0's, the USV's and node 0's entries in full (N = 2, 30 nodes); the
    other AUVs and nodes as one row each block, and the width for each N."""
    from usvauv_mj.suite.global_state import STATE_NODE, state_dim, state_layout

    layout = state_layout(2)
    out = ["| index (N = 2) | name | unit | meaning |", "|---|---|---|---|"]
    a1, nodes = layout.slice("auv1_"), layout.slice("node")
    per_node = len(STATE_NODE)
    for i, f in enumerate(layout):
        if i == a1.start:
            out.append(f"| {a1.start}–{a1.stop - 1} | `{layout[a1.start].name}` … "
                       f"`{layout[a1.stop - 1].name}` | | AUV 1: the same entries as AUV 0 "
                       "(one block per AUV, in index order) |")
        elif i == nodes.start + per_node:
            out.append(f"| {i}–{nodes.stop - 1} | `{f.name}` … `{layout[nodes.stop - 1].name}` "
                       "| | nodes 1 to 29: the same entries as node 0 (one block per node) |")
        if a1.start <= i < a1.stop or i >= nodes.start + per_node:
            continue
        out.append(f"| {i} | `{f.name}` | {_cell(f.unit)} | {_cell(f.meaning)} |")
    widths = ", ".join(f"N = {n}: {state_dim(n)}" for n in (1, 2, 3, 4))
    return "\n".join(out) + f"\n\nWidth with the paper's 30 nodes: {widths}.\n"


def interface_layouts_md() -> str:
    from usvauv_mj.wrappers.layouts import INTERFACES, observation_choices, observation_layout

    what = {"dm_control": "one row of `time_step.observation[kind]`",
            "gymnasium": "`observation_space` (one AUV)",
            "gymnasium_multi": "`observation_space`: AUV 0's vector, then AUV 1's …, "
                               "AUV k's entries named `auv{k}.<name>`",
            "pettingzoo": "`observation_space(agent)` (parallel and AEC)",
            "torchrl": "one row of `(\"agents\", \"observation\")`",
            "torchrl_usv": "one row of `(\"agents\", \"observation\")` (the USV)"}
    out = ["| interface | vector | `observation=` | N = 1 | N = 2 | N = 3 | N = 4 |",
           "|---|---|---|---|---|---|---|"]
    for interface in INTERFACES:
        for kind in observation_choices(interface):
            widths = []
            for n in (1, 2, 3, 4):
                if interface == "gymnasium" and n > 1:
                    widths.append("–")
                else:
                    widths.append(str(observation_layout(interface, kind, n).width))
            out.append(f"| `{interface}` | {what[interface]} | `{kind}` | "
                       + " | ".join(widths) + " |")
    return "\n".join(out) + "\n"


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
    "usv-observation-layout": usv_observation_layout_md,
    "global-state-layout": global_state_layout_md,
    "interface-layouts": interface_layouts_md,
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
