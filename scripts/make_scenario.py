#!/usr/bin/env python3
"""Make a scenario file with N agents on a chosen communication graph from a base scenario.

    make_scenario.py --agents N --graph ring|line|star|complete|random [--mean-degree D]
                     [--seed S] [--config BASE] [--set dotted.key=value ...] --out FILE

The file is BASE (default config/paper.yaml) with agents quav1..quavN flying BASE's first
agent's reference with phases 2 pi i / N, starting 0.8 of the radius from the centre in that
direction with yaw offsets 0.05 (i mod 4) rad (the conventions of fleet_scaling.ring_fleet),
and the graph's adjacency with unit weights: ring (N >= 3), line (the path 1-2-...-N), star
(quav1 the hub), complete, or random: a connected graph with mean degree D (default 3, or
N - 1 when smaller), drawn with --seed S (default 0): a uniform random spanning tree, then
uniformly drawn extra edges up to round(D N / 2) edges (quav_sim.study.scenario_maker). D must lie
between 2 (N - 1) / N (a tree) and N - 1 (complete). Faults, rotor faults, disturbances,
per-agent sensor settings and network links of BASE stay on the agents they name when those
exist (links: when linked in the new graph; network.graphs switches only when the graph is
BASE's own); the others are dropped, all named in one note on stderr. The scenario is named
``<BASE name>_<graph>_<N>``; a comment at the top of the file gives the command that made it
(BASE's comments are not copied).

--set overrides values of the MADE scenario (after the agents and the graph are made: so
agents.quav9.initial.euler_rad=[0,0,0.2] addresses the new ninth agent), as run_formation.py
--set would on the file. The result is validated like any scenario file before it is written
(atomically: a temporary file beside FILE, then renamed); missing directories are created.

Prints one line: the file, the agents, the graph, its edges and mean degree.
Exit codes: 0 written; 2 bad input (one line on stderr naming the flag or the field, nothing
written): N outside 2..1000 (3.. for a ring), an unknown graph, D out of range, --mean-degree
or --seed with a graph other than random, a bad --set or BASE, an --out that cannot be
written or is BASE itself.
"""

import argparse
import math
import os
import shlex
import sys
import tempfile
import textwrap

EXIT_OK, EXIT_BAD_INPUT = 0, 2
PROG = 'make_scenario.py'
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_CONFIG = os.path.join(ROOT, 'config', 'paper.yaml')
MIN_AGENTS = 2          # a formation needs two


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line and exits 2."""

    def error(self, message: str) -> None:
        sys.stderr.write(f'{self.prog}: error: {message} (see --help)\n')
        sys.exit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    from quav_sim.study.scenario_maker import GRAPH_KINDS
    parser = OneLineParser(prog=PROG, description=__doc__.split('\n\n')[0],
                           formatter_class=argparse.RawDescriptionHelpFormatter,
                           epilog=__doc__.split('\n\n', 2)[2])
    parser.add_argument('--agents', type=int, required=True, metavar='N',
                        help=f'number of agents ({MIN_AGENTS} to 1000; a ring 3 or more)')
    parser.add_argument('--graph', required=True, choices=GRAPH_KINDS,
                        help='communication graph')
    parser.add_argument('--mean-degree', type=float, metavar='D',
                        help='random only: mean degree (default 3, or N - 1 when smaller)')
    parser.add_argument('--seed', type=int, metavar='S',
                        help='random only: seed of the graph draw (default 0)')
    parser.add_argument('--config', default=DEFAULT_CONFIG, metavar='BASE',
                        help='base scenario YAML (default: config/paper.yaml)')
    parser.add_argument('--set', dest='overrides', action='append', default=[],
                        metavar='KEY=VALUE', help='override a value of the made scenario '
                        '(repeatable), e.g. timing.duration_s=20')
    parser.add_argument('--out', required=True, metavar='FILE', help='scenario file to write')
    return parser


def plural(count: int, noun: str) -> str:
    if count == 1:
        return f'1 {noun}'
    return f'{count} ' + (noun[:-1] + 'ies' if noun.endswith('y') else noun + 's')


def fail(message: str) -> int:
    sys.stderr.write(f'{PROG}: error: {message}\n')
    return EXIT_BAD_INPUT


def _ceil(value: float, digits: int = 4) -> str:
    return f'{math.ceil(value * 10 ** digits - 1e-9) / 10 ** digits:g}'


def same_file(a: str, b: str) -> bool:
    """Whether paths ``a`` and ``b`` name one file (through links too)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_args(args) -> str | None:
    """The one-line complaint about the flags, or None."""
    from quav_sim.study.scenario_maker import MAX_AGENTS, mean_degree_ok, mean_degree_range
    if same_file(args.out, args.config):
        return f'--out: {args.out} is the --config file; write the new scenario elsewhere'
    n = args.agents
    if not MIN_AGENTS <= n <= MAX_AGENTS:
        return (f'--agents: got {n}, expected {MIN_AGENTS} to {MAX_AGENTS} agents (a '
                f'formation needs two)')
    if args.graph == 'ring' and n < 3:
        return f'--agents: got {n}, expected at least 3 for --graph ring (use --graph line)'
    if args.graph != 'random':
        for flag, value in (('--mean-degree', args.mean_degree), ('--seed', args.seed)):
            if value is not None:
                return f'{flag}: only for --graph random (got --graph {args.graph})'
        return None
    if args.seed is not None and args.seed < 0:
        return f'--seed: got {args.seed}, expected an integer >= 0'
    if args.mean_degree is not None and not mean_degree_ok(n, args.mean_degree):
        lo, hi = mean_degree_range(n)
        return (f'--mean-degree: got {args.mean_degree:g}, expected {_ceil(lo)} to {hi:g} for '
                f'{n} agents (a connected graph has N - 1 to N (N - 1) / 2 edges, mean degree '
                f'2 E / N)')
    return None


def write_atomic(path: str, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory."""
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f'.{os.path.basename(path)}.', suffix='.partial',
                               dir=directory)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as stream:
            stream.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.remove(tmp)
        except OSError:
            pass
        raise


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser().parse_args(argv)
    complaint = check_args(args)
    if complaint:
        return fail(complaint)
    if os.path.isdir(args.out):
        return fail(f'--out: {args.out} is a directory, expected a file path')

    from quav_core import yaml_text
    from quav_core.config import apply_override, read_yaml, scenario_from_dict
    from quav_core.errors import ConfigError
    from quav_sim.study import scenario_maker as sm

    n, kind = args.agents, args.graph
    mean_degree = seed = None
    if kind == 'random':
        mean_degree = (args.mean_degree if args.mean_degree is not None
                       else min(sm.DEFAULT_MEAN_DEGREE, n - 1.0))
        seed = 0 if args.seed is None else args.seed
    try:
        base_raw = read_yaml(args.config)
        base = scenario_from_dict(base_raw)
        raw, dropped = sm.make_fleet(base_raw, n, kind, mean_degree, seed)
        for assignment in args.overrides:
            apply_override(raw, assignment)
        made = scenario_from_dict(raw)
    except ConfigError as exc:
        return fail(str(exc))

    edges = sm.edge_count(made.graph.adjacency)
    degree = 2.0 * edges / n
    asked = f' (seed {seed}, mean degree {mean_degree:g} asked)' if kind == 'random' else ''
    shown_base = (os.path.relpath(args.config, ROOT)
                  if os.path.abspath(args.config).startswith(ROOT + os.sep) else args.config)
    header = '\n'.join([
        f'Made by scripts/make_scenario.py from {shown_base} (scenario {base.name}):',
        '  ' + shlex.join(['scripts/make_scenario.py', *argv]),
        f'{n} agents on the first agent\'s circle (phases 2 pi i / {n}), graph {kind}{asked}: '
        f'{plural(edges, "edge")}, mean degree {degree:.3g}.',
        *([f'Dropped from the base (agents or links not in this fleet): {", ".join(dropped)}.']
          if dropped else []),
        'The comments of the base file are not copied: see it for the meaning of each value.'])
    header = '\n'.join(textwrap.fill(line, 94, subsequent_indent='  ', break_on_hyphens=False)
                       if not line.startswith('  ') else line for line in header.splitlines())
    text = sm.to_yaml(raw, header)
    # What is written is what loads: validate the very text (to_yaml checks that it loads
    # back to the mapping validated above; this checks the loader agrees).
    scenario_from_dict(yaml_text.safe_load(text))
    try:
        write_atomic(args.out, text)
    except OSError as exc:
        return fail(f'--out: cannot write {args.out}: {exc.strerror or exc}')
    if dropped:
        sys.stderr.write(f'{PROG}: note: dropped {plural(len(dropped), "entry")} of the base '
                         f'naming agents or links not in the new fleet (quav1..quav{n}, '
                         f'{kind} graph): {", ".join(dropped)}\n')
    faults = [plural(len(made.faults), 'fault')]
    if made.rotor_faults:
        faults.append(plural(len(made.rotor_faults), 'rotor fault'))
    print(f'{PROG}: wrote {args.out} ({made.name}): {n} agents, {kind} graph'
          + (f' (seed {seed})' if kind == 'random' else '')
          + f', {plural(edges, "edge")}, mean degree {degree:.3g}, {", ".join(faults)}'
          + (f', {len(dropped)} dropped' if dropped else ''))
    return EXIT_OK


if __name__ == '__main__':
    sys.exit(main())
