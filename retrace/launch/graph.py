"""The graph of a set of processes, from their node specs: who writes and who reads each key, and
what is wrong with it before anything starts.

A process is a ``retrace`` command line (a launch file's ``command``, or one the demo starts);
its command names its node spec (``retrace.processes.node_specs``), and its options, read by the
command's own parser, fill in the spec's keys (``cmd_vel/{name}``, the recorder's KEYs) and the
ports that exist only with some options. The options are read for their keys only: values are
not converted or checked here (a file that exists only on the robot does not fail a check on the
laptop); a command line the parser refuses (an unknown option, one missing) is a problem.

The rules (:meth:`Graph.problems`), over every process of the launch, whatever its host:

* an input must have a writer: an output of some process whose key it matches (``cmd_vel/*``
  matches ``cmd_vel/smc``), unless the spec marks it optional (the recorder's and the viewer's
  everything, a simulator's pace reports; not keys given by name, ``record odom camera/image``)
  or the launch file names its key in ``from_outside`` (written by a process started by hand,
  e.g. ``retrace repeat``);
* an output must have a reader, unless the spec marks it as one for tools and people (status,
  log lines, the planner's state and corrections: ``retrace echo``, ``view`` and ``record`` take
  them). A recorder or a viewer in the launch reads everything;
* a command that is not a node (``retrace status``) is left out, with a warning.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import difflib
import io
from collections.abc import Iterable, Mapping, Sequence

from retrace.launch.launch_file import LaunchFile
from retrace.runtime.node import InputSpec, NodeSpec, OutputSpec, ResolvedNode, intersects


class GraphError(ValueError):
    """A process whose command line cannot be read; says which and why."""


@dataclasses.dataclass(frozen=True)
class Process:
    """One process of the graph: its label (the launch file's name), host, command line, spec and ports."""

    label: str
    host: str
    argv: tuple[str, ...]
    node: ResolvedNode

    @property
    def spec(self) -> NodeSpec:
        return self.node.spec


@dataclasses.dataclass(frozen=True)
class Edge:
    """A key written by one process (``writer``) and read by another (``reader``, through ``read_as``)."""

    key: str
    writer: str
    reader: str
    read_as: str


def lenient_parse(parser: argparse.ArgumentParser, argv: Sequence[str]) -> argparse.Namespace:
    """``argv`` read by ``parser`` for its keys: no value converted or checked (``type=`` is
    skipped), but an unknown or missing option is a GraphError with the parser's words."""
    for action in parser._actions:  # argparse keeps its options there; this parser is a fresh copy
        action.type = None
    stderr = io.StringIO()
    try:
        with contextlib.redirect_stderr(stderr):
            return parser.parse_args(list(argv))
    except SystemExit:
        lines = [line for line in stderr.getvalue().splitlines() if line.strip()]
        raise GraphError(lines[-1] if lines else "its options cannot be read") from None


class Graph:
    """Processes and the keys between them."""

    def __init__(self, processes: Sequence[Process], from_outside: Iterable[str] = (),
                 warnings: Iterable[str] = ()) -> None:
        self.processes = list(processes)
        self.from_outside = tuple(from_outside)
        self.warnings = list(warnings)

    @classmethod
    def of_commands(cls, commands: Iterable[tuple[str, str, Sequence[str]]], specs: Mapping[str, NodeSpec],
                    from_outside: Iterable[str] = (), named_by_label: bool = True) -> Graph:
        """The graph of ``(label, host, argv)`` command lines (``argv`` without ``retrace``); with
        ``named_by_label`` a process gets ``--name LABEL``, as ``retrace up`` starts it (else it
        keeps the name its options give)."""
        processes: list[Process] = []
        warnings: list[str] = []
        for label, host, argv in commands:
            if not argv:
                raise GraphError(f"{label}: no command")
            spec = specs.get(argv[0])
            if spec is None:
                warnings.append(f"{label}: `retrace {argv[0]}` is not a node: its keys are not checked")
                continue
            try:
                args = lenient_parse(spec.parser(), [*argv[1:], *(["--name", label] if named_by_label else [])])
            except GraphError as exc:
                raise GraphError(f"{label}: {exc}") from None
            if args.name is None and spec.name == "controller":
                args.name = args.law  # a controller is named after its law unless told otherwise
            processes.append(Process(label, host, tuple(argv), spec.resolve(args)))
        return cls(processes, from_outside, warnings)

    # ------------------------------------------------------------------ edges
    def writers_of(self, key: str) -> list[tuple[Process, OutputSpec, str]]:
        """Every output whose key matches the key expression ``key``."""
        return [(p, port, k) for p in self.processes for port, k in p.node.outputs if intersects(k, key)]

    def readers_of(self, key: str) -> list[tuple[Process, InputSpec, str]]:
        """Every input whose key expression matches ``key``."""
        return [(p, port, k) for p in self.processes for port, k in p.node.inputs if intersects(k, key)]

    def edges(self) -> list[Edge]:
        """Writer → reader of every written key (a reader of ``**`` too)."""
        out = []
        for p in self.processes:
            for _, key in p.node.outputs:
                out += [Edge(key, p.label, reader.label, read_as) for reader, _, read_as in self.readers_of(key)]
        return out

    # ------------------------------------------------------------------ the check
    def problems(self) -> list[str]:
        """Inputs nothing writes and outputs nothing reads, each in a line (empty: the graph holds)."""
        out: list[str] = []
        written = sorted({k for p in self.processes for _, k in p.node.outputs})
        for p in self.processes:
            for port, key in p.node.inputs:
                optional = port.optional and key not in p.node.given  # keys asked for by name must be written
                if optional or self.writers_of(key) or any(intersects(key, o) for o in self.from_outside):
                    continue
                out.append(f"{p.label} (retrace {p.spec.command}) reads {key}, which no process writes"
                           + _did_you_mean(key, written))
            for port, key in p.node.outputs:
                if port.tools or self.readers_of(key):
                    continue
                out.append(f"{p.label} (retrace {p.spec.command}) writes {key}, which no process reads")
        return out


def _did_you_mean(key: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(key, [k for k in known if k != key], n=1, cutoff=0.75)
    return f" (did you mean {close[0]}?)" if close else ""


def launch_graph(launch: LaunchFile) -> Graph:
    """The graph of every process of a launch file, on every host (GraphError: a command line that
    cannot be read, with the file and the process named)."""
    from retrace.processes import node_specs

    try:
        return Graph.of_commands(((p.name, p.host, p.command) for p in launch.processes), node_specs(),
                                 launch.from_outside)
    except GraphError as exc:
        raise GraphError(f"{launch.path}: {exc}") from None


def refusal(launch: LaunchFile, graph: Graph) -> str | None:
    """The one line with which `retrace up` refuses ``launch``, or None if its graph holds."""
    problems = graph.problems()
    if not problems:
        return None
    more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
    return (f"refusing to start {launch.path}: {problems[0]}{more}; `retrace graph --launch {launch.path}` "
            "shows its keys (a key written by a process started by hand goes in from_outside)")
