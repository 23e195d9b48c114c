"""``retrace graph``: the processes and the keys between them, from the node specs.

Without a file: every node retrace has, what it reads and writes (key, message type, how it
queues, the rate it writes at, the options a port needs), then every key with its writers and
readers. ``--launch FILE``: the processes of a launch file (every host), the keys between them,
and the check ``retrace up`` makes before it starts anything (exit 1 if it would refuse the
file). ``--demo teach|repeat``: the processes of a demo phase. ``--dot`` writes the graph for
Graphviz (``retrace graph --launch F --dot | dot -Tsvg > graph.svg``); ``--markdown`` the key table
of the README. Keys are relative to ``retrace/<robot>/``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from retrace.launch.graph import Graph, GraphError, launch_graph, refusal
from retrace.launch.launch_file import LaunchFileError, load_launch_file
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain
from retrace.runtime.node import InputSpec, NodeSpec, OutputSpec, pattern, shown


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace graph``."""
    parser = ArgumentParser(prog="retrace graph", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--launch", default=None, metavar="FILE", help="the graph of a launch file, checked")
    which.add_argument("--demo", choices=["teach", "repeat"], default=None,
                       help="the graph of a phase of `retrace demo` (default options)")
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--dot", nargs="?", const="-", default=None, metavar="FILE",
                     help="write Graphviz DOT (to FILE, default standard output)")
    out.add_argument("--markdown", action="store_true", help="the key table of the README (every node's keys)")
    return parser


# ---------------------------------------------------------------------- words for ports
def _type(message: type | None) -> str:
    return message.__name__ if message is not None else "any"


def _delivery(port: InputSpec) -> str:
    if port.latest:
        text = "latest only"
    elif port.policy is None:
        text = "callback"
    elif port.per_key:
        text = f"latest per key (up to {port.policy.capacity})"
    elif port.policy.capacity == 1:
        text = "latest"
    else:
        text = f"queue of {port.policy.capacity}"
    return text + (", stamp order" if port.ordered else "")


def _notes(port: InputSpec | OutputSpec) -> str:
    notes = [port.when.text] if port.when else []
    if isinstance(port, InputSpec) and port.optional:
        notes.append("optional")
    if isinstance(port, OutputSpec) and port.tools:
        notes.append("for tools")
    return f"  [{'; '.join(notes)}]" if notes else ""


def _table(rows: list[list[str]], indent: str = "") -> list[str]:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return [indent + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]


# ---------------------------------------------------------------------- every node
def catalogue(specs: dict[str, NodeSpec]) -> str:
    """Every node with its ports, then every key with its writers and readers."""
    lines = [f"{len(specs)} nodes; keys under retrace/<robot>/, <name> the instance's name. Besides its own keys every",
             "node writes its log lines on @log/<kind>/<name> and, with --sim-time, reads sim/clock; a paced one",
             "also writes sim/pace/<name> with --sim-time, for a lockstep simulator.", ""]
    for command, spec in specs.items():
        lines.append(f"{command}  (kind {spec.kind}{', paced' if spec.paced else ''})  {spec.about}")
        rows = [["in", shown(p.key), _type(p.message), _delivery(p), p.about + _notes(p)] for p in spec.inputs
                if not p.by_runtime]
        rows += [["out", shown(p.key), _type(p.message), p.rate, p.about + _notes(p)] for p in spec.outputs
                 if not p.by_runtime]
        rows += [["srv", shown(s.key), "ServiceReply", s.asked_by, s.about] for s in spec.services]
        lines += _table(rows, "  ") if rows else ["  (no keys)"]
        lines.append("")
    lines.append("keys (written by → read by; `record` and `view` read every key):")
    lines += _table([[key, message, ", ".join(w) or "—", ", ".join(r) or "—"]
                     for key, message, w, r in key_rows(specs)], "  ")
    return "\n".join(lines)


#: Inputs that take every key (record, view): the key table names them once, not on every row.
EVERYTHING = ("**", "@log/**")


def key_rows(specs: dict[str, NodeSpec]) -> list[tuple[str, str, list[str], list[str]]]:
    """(key, message type, writers, readers) of every key some node writes (a replay's recorded
    keys and the readers of every key left out; the runtime's keys of every node said once)."""
    writes: dict[str, tuple[str, str, list[str]]] = {}
    for command, spec in specs.items():
        for port in spec.outputs:
            if pattern(port.key, port.default) == ["**"]:
                continue  # a replay writes what it recorded
            entry = writes.setdefault(shown(port.key), (port.key, _type(port.message), []))
            entry[2].append(_everyone(port, spec) if port.by_runtime else _who(command, port))
    rows = []
    for key, (template, message, writers) in sorted(writes.items()):
        written = pattern(template)
        readers = []
        for command, spec in specs.items():
            for port in spec.inputs:
                reads = [r for r in pattern(port.key, port.default) if r not in EVERYTHING]
                if any(_intersects(r, w) for r in reads for w in written):
                    readers.append(_everyone(port, spec) if port.by_runtime else _who(command, port, key))
        rows.append((key, message, list(dict.fromkeys(writers)), list(dict.fromkeys(readers))))
    return rows


def _who(command: str, port: InputSpec | OutputSpec, key: str | None = None) -> str:
    notes = [shown(port.key)] if key is not None and shown(port.key) != key else []
    notes += [port.when.text] if port.when else []
    return command + (f" ({', '.join(notes)})" if notes else "")


def _everyone(port: InputSpec | OutputSpec, spec: NodeSpec) -> str:
    who = "every paced node" if port.key.startswith("sim/pace/") else "every node"
    return who + (f" ({port.when.text})" if port.when else "")


def _intersects(a: str, b: str) -> bool:
    from retrace.runtime.node import intersects

    return intersects(a, b)


def markdown(specs: dict[str, NodeSpec]) -> str:
    """The README's key table: every data key, then the control plane."""
    lines = ["| key | message | written by | read by |", "|---|---|---|---|"]
    for key, message, writers, readers in key_rows(specs):
        lines.append(f"| `{key}` | {message} | {', '.join(writers)} | {', '.join(readers) or 'tools'} |")
    lines.append("| `@live/<kind>/<name>/<instance>` | liveliness token | every process | `retrace status`, the "
                 "selector (controllers') |")
    lines.append("| `@srv/<kind>/<name>/<instance>/status` | ProcessStatus (request/reply) | every process | "
                 "`retrace status`, the demo |")
    for command, spec in specs.items():
        for service in spec.services:
            asked_by = service.asked_by.replace("|", "\\|")  # a | inside a cell ends it
            lines.append(f"| `{shown(service.key)}` | ServiceReply (request/reply) | {command} | `{asked_by}` |")
    lines.append("")
    lines.append("`retrace record` and `retrace view` read every key (`**` and `@log/**`); `retrace replay` "
                 "writes the keys it recorded; `retrace teleop` (a tool, not a node) writes `cmd_vel`. \"tools\": "
                 "read by people and tools (`retrace echo`, `status`, `view`, `record`), no node needs it.")
    return "\n".join(lines)


# ---------------------------------------------------------------------- one graph
def describe(graph: Graph, title: str) -> str:
    """A launch's (or a demo phase's) processes, then each key with its writers and readers."""
    lines = [title, ""]
    rows = [[p.label, p.host, "retrace " + " ".join(p.argv)] for p in graph.processes]
    lines += _table([["process", "host", "command"], *rows])
    lines.append("")
    keys: dict[str, tuple[str, list[str]]] = {}
    for p in graph.processes:
        for port, key in p.node.outputs:
            if not key.startswith("@log/"):
                keys.setdefault(key, (_type(port.message), []))[1].append(p.label)
    unwritten = {key: _type(port.message) for p in graph.processes for port, key in p.node.inputs
                 if not port.optional and not graph.writers_of(key)}
    table = [["key", "message", "written by", "read by"]]
    for key, (message, writers) in sorted(keys.items()):
        readers = [r.label + ("" if read_as == key else f" ({read_as})") for r, _, read_as in graph.readers_of(key)
                   if read_as not in EVERYTHING]
        table.append([key, message, ", ".join(writers), ", ".join(dict.fromkeys(readers)) or "—"])
    for key, message in sorted(unwritten.items()):
        outside = any(_intersects(key, o) for o in graph.from_outside)
        readers = [r.label for r, _, read_as in graph.readers_of(key) if read_as not in EVERYTHING]
        table.append([key, message, "(from outside)" if outside else "— NOTHING", ", ".join(dict.fromkeys(readers))])
    lines += _table(table)
    everything = sorted({p.label for p in graph.processes for _, k in p.node.inputs if k in EVERYTHING})
    lines.append("")
    lines.append("every process writes its log lines on @log/<kind>/<name>"
                 + (f"; {', '.join(everything)} read{'s' if len(everything) == 1 else ''} every key"
                    if everything else ""))
    return "\n".join(lines)


def dot(graph: Graph | None, specs: dict[str, NodeSpec]) -> str:
    """Graphviz DOT: processes as boxes, keys as ellipses labelled with their message type."""
    lines = ["digraph retrace {", "  rankdir=LR;", '  node [fontname="Helvetica", fontsize=10];']
    edges: list[tuple[str, str, str]] = []  # (process, key, "in"/"out")
    types: dict[str, str] = {}
    if graph is not None:
        names = [p.label for p in graph.processes]
        for p in graph.processes:
            for port, key in p.node.outputs:
                edges.append((p.label, key, "out"))
                types[key] = _type(port.message)
            for port, key in p.node.inputs:
                writers = graph.writers_of(key)
                for _, _, written in writers:
                    edges.append((p.label, written, "in"))
                if not writers:
                    edges.append((p.label, key, "in"))
                types.setdefault(key, _type(port.message))
    else:
        names = list(specs)
        for command, spec in specs.items():
            for port in spec.outputs:
                edges.append((command, shown(port.key), "out"))
                types[shown(port.key)] = _type(port.message)
            for port in spec.inputs:
                edges.append((command, shown(port.key), "in"))
                types.setdefault(shown(port.key), _type(port.message))
    for name in names:
        lines.append(f'  "p:{name}" [shape=box, style=filled, fillcolor="#dde8f7", label="{name}"];')
    for key, message in sorted(types.items()):
        lines.append(f'  "k:{key}" [shape=ellipse, label="{key}\\n{message}"];')
    for process, key, direction in dict.fromkeys(edges):
        a, b = (f"p:{process}", f"k:{key}") if direction == "out" else (f"k:{key}", f"p:{process}")
        lines.append(f'  "{a}" -> "{b}";')
    lines.append("}")
    return "\n".join(lines)


def _write(text: str, where: str) -> None:
    if where == "-":
        print(text)
    else:
        Path(where).write_text(text + "\n")
        print(f"wrote {where}", file=sys.stderr)


def demo_graph(phase: str) -> Graph:
    """The graph of a demo phase with the demo's default options (its processes keep their own names)."""
    from retrace.demo.pipeline import DemoOptions, phase_commands
    from retrace.processes import node_specs

    commands = phase_commands(phase, DemoOptions(), Path("runs/demo"))
    return Graph.of_commands(((label, "localhost", argv) for label, argv in commands), node_specs(),
                             named_by_label=False)


def main(argv: list[str] | None = None) -> int:
    """Print the graph; exit 1 if a launch file's graph does not hold (or cannot be read)."""
    args = build_parser().parse_args(argv)
    from retrace.processes import node_specs

    specs = node_specs()
    graph: Graph | None = None
    refused: str | None = None
    try:
        if args.launch:
            launch = load_launch_file(args.launch)
            graph = launch_graph(launch)
            refused = refusal(launch, graph)
            title = f"{args.launch}: {len(graph.processes)} processes, robot {launch.robot}"
        elif args.demo:
            graph = demo_graph(args.demo)
            refused = "; ".join(graph.problems()) or None
            title = f"retrace demo, {args.demo} phase: {len(graph.processes)} processes"
    except (LaunchFileError, GraphError) as exc:
        print(f"retrace graph: {exc}", file=sys.stderr)
        return 1
    if args.dot:
        _write(dot(graph, specs), args.dot)
    elif args.markdown:
        print(markdown(specs))
    elif graph is None:
        print(catalogue(specs))
    else:
        print(describe(graph, title))
        for warning in graph.warnings:
            print(f"warning: {warning}")
        print(f"\ncheck: {refused}" if refused else "\ncheck: every input has a writer and every output a reader")
    return 1 if refused else 0
