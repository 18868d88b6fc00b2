"""Scenario files with n agents on a chosen communication graph, made from a base scenario.

The pure part of ``scripts/make_scenario.py``; it works on the plain mappings of scenario
files (``quav_core.config.read_yaml`` or ``scenario_to_dict``), never on files.

**The fleet** (:func:`fleet_agents`, the conventions of ``fleet_scaling.ring_fleet``): agent i
(0-based) is ``quav{i+1}``; it flies the base's first agent's reference with phase
``2 pi i / n`` (every other reference value as the first agent's), starts at rest at 0.8 of the
circle's radius from the centre in the direction of that phase (0.4 m on the paper's 0.5 m
circle), at the centre's height, level, with yaw ``0.05 (i mod 4)`` rad (the paper's 0, 0.05,
0.1, 0.15, repeated), and the first agent's initial velocity and body rates. Positions and yaws
are rounded to 1e-12 so that the paper's values come out exactly (0.4, not
0.4000000000000001; 0.15, not 0.15000000000000002): four agents on a ring made from
``config/paper.yaml`` are the paper scenario to the last bit.

**The graphs** (:func:`adjacency`, unit weights): ``ring`` i ~ i +- 1 (n >= 3), ``line`` the
path 1-2-...-n, ``star`` agent 1 the hub, ``complete`` every pair, ``random``
(:func:`random_connected`): a uniformly drawn labelled spanning tree (a random Pruefer
sequence, so the graph is connected), then edges drawn uniformly without replacement from the
pairs not yet linked until the graph has E = round(d n / 2) edges (halves up), d the asked
mean degree; the mean degree 2 E / n is then within 1 / n of d, and d must lie in
[2 (n - 1) / n, n - 1] (a tree to the complete graph). Like an Erdos-Renyi G(n, E) graph, but
connected by construction (it is not G(n, E) conditioned on connectivity: tree edges are a
little over-represented). The draw is ``numpy.random.default_rng(seed)``: the same seed gives
the same graph (for a given numpy: its Generator streams are stable across versions in
practice, not by promise).

**What names agents** (:func:`keep_existing_agents`): ``faults``, ``rotor_faults``,
``disturbances`` (those for one agent; those for every agent are kept), ``sensors.agents``, and
the network model's ``edges`` and ``cuts`` are kept when the agents they name exist (and, for
edges and cuts, are linked in the new graph); ``network.graphs`` (switches to other n x n
graphs) are kept only when the new graph is the base's. Everything dropped is reported.
"""

import copy
import math
from typing import Any

import numpy as np
import yaml

from quav_core import yaml_text

GRAPH_KINDS = ('ring', 'line', 'star', 'complete', 'random')
DEFAULT_MEAN_DEGREE = 3.0
MAX_AGENTS = 1000
YAW_STEP_RAD = 0.05
START_RADIUS_FRACTION = 0.8
_ROUND = 12


def _clean(value: float) -> float:
    """``value`` rounded to 1e-12, without a negative zero."""
    return round(value, _ROUND) + 0.0


# ---------------------------------------------------------------------------------------------
# Agents


def agent_name(i: int) -> str:
    """Name of agent i (0-based): quav1, quav2, ..."""
    return f'quav{i + 1}'


def fleet_agents(template: dict, n: int) -> list[dict]:
    """``n`` agent mappings spread evenly on ``template``'s circle (see the module doc).

    ``template`` is an agent mapping of a scenario file (``agents[0]``); it is not changed.
    """
    ref = template['reference']
    center = [float(c) for c in ref.get('center_w_m', (0.0, 0.0, 0.0))]
    radius = float(ref['radius_m'])
    agents = []
    for i in range(n):
        agent = copy.deepcopy(template)
        phase = 2.0 * math.pi * i / n
        agent['name'] = agent_name(i)
        agent['reference']['phase_rad'] = phase
        start = START_RADIUS_FRACTION * radius
        agent['initial']['position_w_m'] = [_clean(center[0] + start * math.cos(phase)),
                                            _clean(center[1] + start * math.sin(phase)),
                                            center[2]]
        agent['initial']['euler_rad'] = [0.0, 0.0, _clean(YAW_STEP_RAD * (i % 4))]
        agents.append(agent)
    return agents


# ---------------------------------------------------------------------------------------------
# Graphs


def edge_count_range(n: int) -> tuple[int, int]:
    """Fewest and most edges of a connected simple graph of ``n`` agents."""
    return n - 1, n * (n - 1) // 2


def mean_degree_range(n: int) -> tuple[float, float]:
    """Smallest and largest mean degree 2 E / n of a connected simple graph of ``n`` agents:
    2 (n - 1) / n (a tree) and n - 1 (complete)."""
    lo, hi = edge_count_range(n)
    return 2.0 * lo / n, 2.0 * hi / n


def mean_degree_ok(n: int, mean_degree: float) -> bool:
    """Whether a connected graph of ``n`` agents can have about this mean degree."""
    lo, hi = mean_degree_range(n)
    return math.isfinite(mean_degree) and lo - 1e-9 <= mean_degree <= hi + 1e-9


def edges_for_mean_degree(n: int, mean_degree: float) -> int:
    """E = round(d n / 2), halves up, within the connected range."""
    lo, hi = edge_count_range(n)
    return min(hi, max(lo, int(math.floor(mean_degree * n / 2.0 + 0.5))))


def _edges_to_adjacency(n: int, edges) -> list[list[int]]:
    adj = [[0] * n for _ in range(n)]
    for i, j in edges:
        adj[i][j] = adj[j][i] = 1
    return adj


def random_tree(n: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """The edges of a uniformly drawn labelled tree on ``n`` nodes (a random Pruefer code)."""
    if n < 2:
        return []
    code = [int(v) for v in rng.integers(0, n, size=n - 2)]
    degree = [1] * n
    for v in code:
        degree[v] += 1
    edges = []
    for v in code:
        leaf = degree.index(1)          # the smallest leaf
        edges.append((min(leaf, v), max(leaf, v)))
        degree[leaf] -= 1
        degree[v] -= 1
    u, w = (k for k in range(n) if degree[k] == 1)
    edges.append((u, w))
    return edges


def random_connected(n: int, mean_degree: float, seed: int | None) -> list[list[int]]:
    """A connected graph of ``n`` nodes with E = round(d n / 2) edges (module doc)."""
    rng = np.random.default_rng(seed)
    edges = set(random_tree(n, rng))
    target = edges_for_mean_degree(n, mean_degree)
    free = [(i, j) for i in range(n) for j in range(i + 1, n) if (i, j) not in edges]
    extra = target - len(edges)
    if extra > 0:
        picked = rng.choice(len(free), size=extra, replace=False)
        edges.update(free[int(k)] for k in picked)
    return _edges_to_adjacency(n, edges)


def adjacency(kind: str, n: int, mean_degree: float | None = None,
              seed: int | None = None) -> list[list[int]]:
    """Unit-weight adjacency of graph ``kind`` (one of GRAPH_KINDS) on ``n`` agents."""
    if kind == 'ring':
        if n < 3:
            raise ValueError('a ring needs at least 3 agents')
        return _edges_to_adjacency(n, [(i, (i + 1) % n) for i in range(n)])
    if kind == 'line':
        return _edges_to_adjacency(n, [(i, i + 1) for i in range(n - 1)])
    if kind == 'star':
        return _edges_to_adjacency(n, [(0, j) for j in range(1, n)])
    if kind == 'complete':
        return _edges_to_adjacency(n, [(i, j) for i in range(n) for j in range(i + 1, n)])
    if kind == 'random':
        return random_connected(n, DEFAULT_MEAN_DEGREE if mean_degree is None else mean_degree,
                                seed)
    raise ValueError(f'unknown graph kind {kind!r}: one of {", ".join(GRAPH_KINDS)}')


def edge_count(adj) -> int:
    """Number of undirected edges of an adjacency matrix."""
    a = np.asarray(adj) > 0
    return int(np.triu(a, 1).sum())


# ---------------------------------------------------------------------------------------------
# Entries that name agents


def _agent(item: dict) -> str:
    return f"agent {item.get('agent')}"


def _linked(adj: np.ndarray, names: list[str], a: str, b: str) -> bool:
    return a != b and bool(adj[names.index(a), names.index(b)])


def keep_existing_agents(raw: dict, graph_changed: bool) -> list[str]:
    """Drop, in place, the entries of ``raw`` (whose ``agents`` and ``graph`` are already the
    new fleet's) that name agents it does not have (module doc); return one note per
    dropped entry, e.g. ``'faults[2] (agent quav3)'``."""
    names = [a['name'] for a in raw['agents']]
    adj = raw['graph']['adjacency']
    notes = []

    def filter_list(holder: dict, key: str, path: str, keep, named) -> None:
        items = holder.get(key)
        if not isinstance(items, list):
            return
        kept, lost = [], []
        for k, item in enumerate(items):
            if not isinstance(item, dict) or keep(item):
                kept.append(item)
            else:
                lost.append(f'{path}[{k}] ({named(item)})')
        if lost:
            holder[key] = kept
            notes.extend(lost)

    def exists(key):
        return lambda item: item.get(key) in names

    filter_list(raw, 'faults', 'faults', exists('agent'), _agent)
    filter_list(raw, 'rotor_faults', 'rotor_faults', exists('agent'), _agent)
    filter_list(raw, 'disturbances', 'disturbances',
                lambda d: d.get('agent') is None or d.get('agent') in names, _agent)
    sensors = raw.get('sensors')
    if isinstance(sensors, dict):
        filter_list(sensors, 'agents', 'sensors.agents', exists('agent'), _agent)
    network = raw.get('network')
    if isinstance(network, dict):
        if graph_changed:
            filter_list(network, 'graphs', 'network.graphs', lambda g: False,
                        lambda g: f"switch at {g.get('time_s')} s to a graph of the base")
        # Links are checked against the graph and the switches kept, as the loader does.
        union = np.asarray(adj, dtype=float) > 0
        for switch in network.get('graphs') or []:
            if isinstance(switch, dict) and np.shape(switch.get('adjacency')) == union.shape:
                union |= np.asarray(switch['adjacency'], dtype=float) > 0
        filter_list(network, 'edges', 'network.edges',
                    lambda e: (e.get('sender') in names and e.get('receiver') in names
                               and _linked(union, names, e['sender'], e['receiver'])),
                    lambda e: f"link {e.get('sender')} -> {e.get('receiver')}")
        filter_list(network, 'cuts', 'network.cuts',
                    lambda c: (isinstance(c.get('agents'), list) and len(c['agents']) == 2
                               and all(a in names for a in c['agents'])
                               and _linked(union, names, *c['agents'])),
                    lambda c: 'link ' + '-'.join(map(str, c.get('agents', []))))
    return notes


# ---------------------------------------------------------------------------------------------
# The whole file


def make_fleet(base: dict, n: int, kind: str, mean_degree: float | None = None,
               seed: int | None = None) -> tuple[dict, list[str]]:
    """The mapping of ``base`` (a scenario mapping; not changed) with ``n`` agents on graph
    ``kind``, named ``<base name>_<kind>_<n>``, and the notes of what was dropped."""
    raw = copy.deepcopy(base)
    old_adj = [[float(v) for v in row] for row in raw['graph']['adjacency']]
    raw['agents'] = fleet_agents(raw['agents'][0], n)
    new_adj = adjacency(kind, n, mean_degree, seed)
    raw['graph'] = {'adjacency': new_adj}
    notes = keep_existing_agents(raw, graph_changed=old_adj != [[float(v) for v in row]
                                                                for row in new_adj])
    raw['name'] = f"{raw['name']}_{kind}_{n}"
    return raw, notes


WIDTH = 96


def _scalar(value: Any) -> str:
    """One scalar as YAML text on one line."""
    lines = yaml.safe_dump(value, default_flow_style=True, width=10 ** 9).splitlines()
    if lines and lines[-1] == '...':
        lines = lines[:-1]
    if len(lines) != 1:
        raise ValueError(f'not a one-line scalar: {value!r}')
    return lines[0]


def _is_scalar(value: Any) -> bool:
    return value is None or isinstance(value, (str, int, float, bool))


def _flat(value: Any) -> bool:
    """A scalar, or lists and mappings of scalars and of such lists (one line of flow)."""
    if isinstance(value, list):
        return all(_flat(v) for v in value)
    if isinstance(value, dict):
        return all(_is_scalar(k) and _flat(v) for k, v in value.items())
    return _is_scalar(value)


def _flow(value: Any) -> str:
    """A flat value in flow style on one line."""
    if isinstance(value, list):
        return '[' + ', '.join(_flow(v) for v in value) + ']'
    if isinstance(value, dict):
        return '{' + ', '.join(f'{_scalar(k)}: {_flow(v)}' for k, v in value.items()) + '}'
    return _scalar(value)


def _wrapped_map(head: str, mapping: dict, lines: list[str]) -> None:
    """``head`` followed by a flat mapping in flow style, wrapped at commas under its first
    key, as in config/paper.yaml."""
    items = [f'{_scalar(k)}: {_flow(v)}' for k, v in mapping.items()]
    line = head + '{'
    pad = ' ' * len(line)
    for k, item in enumerate(items):
        piece = item + (',' if k < len(items) - 1 else '}')
        if k and len(line) + 1 + len(piece) > WIDTH:
            lines.append(line)
            line = pad + piece
        else:
            line += (' ' if k else '') + piece
    lines.append(line)


def _fallback(head: str, key: Any, value: Any, indent: str, lines: list[str]) -> None:
    """Anything the layout below does not know, as PyYAML lays it out."""
    text = yaml.safe_dump({key: value}, sort_keys=False, default_flow_style=False, width=WIDTH)
    body = text.splitlines()
    lines.append(head + body[0])
    lines.extend(indent + ln for ln in body[1:])


def _block_map(mapping: dict, indent: str, lines: list[str], depth: int) -> None:
    is_agent = {'name', 'initial', 'reference'} <= set(mapping)
    for key, value in mapping.items():
        head = f'{indent}{_scalar(key)}:'
        if isinstance(value, dict) and value:
            if _flat(value) and (is_agent and key in ('initial', 'reference')):
                _wrapped_map(head + ' ', value, lines)
            elif (depth > 0 and all(_is_scalar(v) for v in value.values())
                  and len(head) + 1 + len(_flow(value)) <= WIDTH):
                lines.append(f'{head} {_flow(value)}')
            else:
                lines.append(head)
                _block_map(value, indent + '  ', lines, depth + 1)
        elif isinstance(value, list) and value and not all(_is_scalar(v) for v in value):
            lines.append(head)
            _block_list(value, indent + '  ', lines, depth + 1)
        elif _flat(value):
            lines.append(f'{head} {_flow(value)}')
        else:
            _fallback(indent, key, value, indent, lines)


def _block_list(items: list, indent: str, lines: list[str], depth: int) -> None:
    for item in items:
        if isinstance(item, dict) and item and not _flat(item):
            sub: list[str] = []
            _block_map(item, indent + '  ', sub, depth + 1)
            lines.append(f'{indent}- ' + sub[0][len(indent) + 2:])
            lines.extend(sub[1:])
        elif isinstance(item, dict) and item and {'name', 'initial', 'reference'} <= set(item):
            sub = []
            _block_map(item, indent + '  ', sub, depth + 1)
            lines.append(f'{indent}- ' + sub[0][len(indent) + 2:])
            lines.extend(sub[1:])
        elif isinstance(item, dict) and item:
            _wrapped_map(f'{indent}- ', item, lines)
        elif _flat(item):
            lines.append(f'{indent}- {_flow(item)}')
        else:
            text = yaml.safe_dump([item], sort_keys=False, default_flow_style=False,
                                  width=WIDTH).splitlines()
            lines.extend(indent + ln for ln in text)


def to_yaml(raw: dict, header: str = '') -> str:
    """The text of a scenario file: ``header`` (its lines made comments) and ``raw`` (keys in
    their order) in the layout of config/paper.yaml: a blank line between sections, lists of
    numbers, matrix rows, list entries of plain values (faults) and an agent's ``initial`` and
    ``reference`` in flow style, short mappings of plain values on one line. The text loads
    back (``yaml.safe_load``) to exactly ``raw``; anything else raises ValueError."""
    lines = [f'# {line}'.rstrip() for line in header.splitlines()]
    for key, value in raw.items():
        if lines:
            lines.append('')
        _block_map({key: value}, '', lines, 0)
    text = '\n'.join(lines) + '\n'
    if yaml_text.safe_load(text) != raw:
        raise ValueError('the YAML text does not load back to the scenario mapping')
    return text
