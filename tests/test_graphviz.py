"""The Diagram's SVG without a system Graphviz: canonical DOT, record labels, WebAssembly render."""

from __future__ import annotations

import re

import pytest

from ttdesign.analysis.simulate import rate_commands
from ttdesign.models.diagram import build_table_diagram
from ttdesign.models.params import table_model
from ttdesign.report.graphviz import canonical_dot, diagram_svg, record_dot


@pytest.fixture(scope="module")
def diagrams(design):
    """Two builds of the same table in one process: Drake numbers their systems differently."""
    commands = rate_commands(design, [0.0, 0.0, 0.0])
    return [build_table_diagram(table_model(design), commands, "simulate").diagram for _ in range(2)]


def test_the_same_diagram_gives_the_same_dot_and_svg(diagrams):
    first, second = (d.GetGraphvizString(max_depth=2) for d in diagrams)
    assert first != second  # raw: process-dependent ids
    assert canonical_dot(first) == canonical_dot(second)
    assert diagram_svg(diagrams[0]) == diagram_svg(diagrams[1])


def test_records_keep_every_port_an_edge_uses(diagrams):
    """Every edge end ``node:port`` of Drake's DOT names a port of a record in the rewrite,
    and no HTML-like label is left (the WebAssembly Graphviz cannot lay them out)."""
    dot = record_dot(canonical_dot(diagrams[0].GetGraphvizString(max_depth=2)))
    assert "<TABLE" not in dot and "<TD" not in dot
    ports = {}
    for node, label in re.findall(r'^(\w+) \[shape=record[^\n]*label="(.*)"\];$', dot, re.M):
        ports[node] = set(re.findall(r"(?<!\\)<(\w+)>", label))
    ends = re.findall(r"(\w+):(\w+):[ew]", "\n".join(line for line in dot.splitlines() if "->" in line))
    assert len(ends) > 200
    for node, port in ends:
        assert port in ports[node], (node, port)


def test_record_text_is_escaped():
    table = (
        's7 [shape=none, border=0, label=<\n<TABLE BORDER="0"><TR><TD COLSPAN="2"><B>Adder</B><BR/>name=a|b {c}'
        '</TD></TR>\n<TR><TD PORT="u0" BORDER="1">x&lt;y</TD><TD PORT="y0" BORDER="1">sum</TD></TR>\n</TABLE>\n>];'
    )
    assert record_dot(table) == r's7 [shape=record, label="Adder\nname=a\|b \{c\}|{{<u0> x\<y}|{<y0> sum}}"];'
