"""The package's import graph (every `import` of hgr_mjx, lazy ones inside functions included, read
with `ast`): no circles, and no import from a lower floor to a higher one."""

from __future__ import annotations

import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# floors, lowest first: a module may import its own floor and those below it
FLOORS = (
    ('hgr_mjx', 'hgr_mjx.files', 'hgr_mjx.argtypes', 'hgr_mjx.runtime', 'hgr_mjx.records', 'hgr_mjx.sharding',
     'hgr_mjx.tensorboard'),
    ('hgr_mjx.envs',),
    ('hgr_mjx.plots', 'hgr_mjx.videos'),
    ('hgr_mjx.experts',),
    ('hgr_mjx.data',),
    ('hgr_mjx.agents',),
    ('hgr_mjx.diagnostics', 'hgr_mjx.evaluation'),
    ('hgr_mjx.pipeline',),
    ('hgr_mjx.tasks', 'hgr_mjx.rundir'),
    ('hgr_mjx.study', 'hgr_mjx.train', 'hgr_mjx.evaluate'),
)


def modules() -> dict[str, str]:
    """dotted name -> file of every module of the package."""
    out = {}
    for d, _, files in os.walk(os.path.join(ROOT, 'hgr_mjx')):
        for f in files:
            if f.endswith('.py'):
                name = os.path.relpath(os.path.join(d, f), ROOT)[:-3].replace(os.sep, '.')
                out[name.removesuffix('.__init__')] = os.path.join(d, f)
    return out


def graph() -> dict[str, set[str]]:
    """module -> the package's modules it imports (a `from pkg import name` of a submodule counts as
    that submodule)."""
    mods = modules()
    out = {}
    for name, path in mods.items():
        deps = set()
        with open(path) as f:
            tree = ast.parse(f.read())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                deps |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                deps |= {f'{node.module}.{a.name}' if f'{node.module}.{a.name}' in mods else node.module
                         for a in node.names}
        out[name] = {d for d in deps if d in mods and d != name}
    return out


def floor(module: str) -> int:
    best = None
    for i, names in enumerate(FLOORS):
        for prefix in names:
            if (module == prefix or module.startswith(prefix + '.')) and (best is None or len(prefix) > best[1]):
                best = (i, len(prefix))
    assert best is not None, f'{module} is on no floor: add it to FLOORS'
    return best[0]


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return found


def test_no_import_circles():
    assert cycles(graph()) == []


def test_no_import_from_a_lower_floor_to_a_higher_one():
    g = graph()
    upward = sorted((m, d) for m, deps in g.items() for d in deps if floor(d) > floor(m))
    assert upward == []


def test_the_checks_see_a_circle_and_an_upward_import():
    assert cycles({'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}) == [['a', 'b', 'c']]
    assert floor('hgr_mjx.data.collectors.maze') > floor('hgr_mjx.envs.locomaze.maps')
    assert 'hgr_mjx.data.store' in graph()['hgr_mjx.data.generate']  # a `from pkg import module` counts
