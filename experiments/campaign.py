"""The paper's table as one GPU campaign: the pending cells of experiments/campaign.yaml, in order,
each started only where its estimate fits the time left, each kept as soon as it ends.

A cell is a dataset, an agent, its variants (experiments/ablations.py VARIANTS, trained as one
vmapped group: they may differ in their pre-training only) and the protocol (seeds, steps,
evaluation interval, episodes per task, final episodes, dtype, matmul precision, base seed). It
is done when a paper record in benchmarks/results/ (or --out) has the same dataset, agent,
variant, protocol and agent config; the revision does not matter. A cell that waits (its
`waits_for`, or a `requires` file that is missing) is listed and never run.

The estimate of a cell is its dataset's generation (only when the file is on no disk: datagen
records, else the env's measured speed, else a per-family default), plus the compile and run time
of the nearest record (the same dataset and agent, else the same family and agent, else the same
dataset; on this device kind where one exists), scaled by lanes x steps, times a margin of 1.15.
Where no record exists, an env_throughput record of the env (a command cell measures it) prices
the cell's evaluation episodes and the dataset's generation, beside the agent's training cost on
any dataset; without one, a family default. A cell starts only if the seconds since the start
plus its estimate fit --budget-s; the first that does not fit ends the sitting, so the order holds (with --fill, later
cells that fit still run). Each result is
written (atomically) the moment its cell ends, so a killed sitting keeps every finished cell, and
a missing dataset is generated into $HGR_MJX_CACHE, where the next sitting on the same machine
finds it. Each record carries the dataset's sidecar (the experts and their measured quality, goals
per episode, the dribbling fraction), so a number on generated data says which data made it. The
sitting's table, estimates beside the seconds each cell took, is kept too
(campaign_sitting_<start>_<device>.json).

  python -m experiments.campaign --plan                       # pending cells and estimates
  python -m experiments.campaign --budget-s 540 --out DIR     # run what fits in 9 minutes
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
import traceback

import yaml

from experiments.ablations import VARIANTS
from hgr_mjx import study, tasks
from hgr_mjx.agents import registry
from hgr_mjx.data import store
from hgr_mjx.envs import registry as env_registry
from hgr_mjx.records import REPO_ROOT, RESULTS_DIR, print_table, steps_label, write_result
from hgr_mjx.runtime import MATMUL_PRECISIONS, enable_compilation_cache, set_matmul_precision

CELLS_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'campaign.yaml')
MARGIN = 1.15  # estimates are recorded times scaled up by this
# per family, where no record exists: seconds to compile, to run 4 lanes x 100k steps with their
# evaluations, and to generate the dataset. Maze figures are rounded up from the H100 / H200 records;
# cube's are a guess from its CPU compile (4-6 min) and the 50k env steps/s its GPU step targets (a
# cell evaluates 4 x 3 x 250 episodes of 200-500 steps), humanoid's from its expert's sittings
FAMILY_DEFAULTS = {'pointmaze': dict(compile_s=70, run_s=300, data_s=60),
                   'antmaze': dict(compile_s=160, run_s=320, data_s=150),
                   'antsoccer': dict(compile_s=200, run_s=600, data_s=150),
                   'cube': dict(compile_s=400, run_s=400, data_s=600),
                   'humanoidmaze': dict(compile_s=300, run_s=900, data_s=900)}
DEFAULT_WORK = 4 * 100_000  # the lanes x steps of FAMILY_DEFAULTS' run_s


@dataclasses.dataclass(frozen=True)
class Protocol:
    """How a cell is run and reported; a record is of the same protocol when all fields agree.

    Attributes:
      seeds: seeds side by side (each variant's lanes share their keys).
      steps: training steps after pre-training.
      eval_interval: steps between evaluation points (the first is before training).
      eval_episodes: episodes per task at every point (OGBench: 50).
      final_eval_episodes: episodes per task for the final policy (0: none).
      compute_dtype: the networks' activations ('float32' or 'bfloat16').
      matmul_precision: JAX's float32 matmul precision (runtime.MATMUL_PRECISIONS).
      base_seed: the seed the run keys are split from.
      max_episode_steps: the evaluation episodes' limit; None: the env's own (a shorter one is a
        CPU check).
    """

    seeds: int = 4
    steps: int = 100_000
    eval_interval: int = 50_000
    eval_episodes: int = 50
    final_eval_episodes: int = 200
    compute_dtype: str = 'bfloat16'
    matmul_precision: str = 'default'
    base_seed: int = 0
    max_episode_steps: int | None = None

    def slug(self) -> str:
        """A file-name tag that tells protocols apart, e.g. '100k-4s-e50k-f200-bfloat16'."""
        parts = [steps_label(self.steps), f'{self.seeds}s', f'e{steps_label(self.eval_interval)}',
                 f'f{self.final_eval_episodes}', self.compute_dtype]
        parts += [] if self.eval_episodes == 50 else [f'{self.eval_episodes}ep']
        parts += [] if self.matmul_precision == 'default' else [self.matmul_precision]
        parts += [] if self.base_seed == 0 else [f'seed{self.base_seed}']
        parts += [] if self.max_episode_steps is None else [f'T{self.max_episode_steps}']
        return '-'.join(parts)


PROTOCOL_KEYS = tuple(f.name for f in dataclasses.fields(Protocol))
CELL_KEYS = ('stage', 'dataset', 'agent', 'variants', 'overrides', 'waits_for', 'requires', 'command', 'result',
             'estimate_s', 'note')


@dataclasses.dataclass(frozen=True)
class Cell:
    """One cell of the campaign: a training cell (dataset, agent, variants) or a command cell (command,
    result, estimate_s).

    Attributes:
      stage: the step of the campaign it belongs to.
      dataset: the task (configs/<dataset>.yaml).
      agent: the agent (agents/registry.py).
      variants: VARIANTS names trained as one vmapped group; () = the agent's defaults.
      overrides: agent config values for every variant (before the variant's own).
      protocol: the Protocol.
      waits_for: why the cell may not run yet (None: it may).
      requires: a repository path that must exist before it runs.
      command: a command cell's `module args...` (run as `python -m`, with --out added).
      result: a command cell's record name (<result>_<device>.json).
      estimate_s: a command cell's estimate.
    """

    stage: int
    dataset: str | None = None
    agent: str | None = None
    variants: tuple[str, ...] = ()
    overrides: dict = dataclasses.field(default_factory=dict, hash=False, compare=False)
    protocol: Protocol = Protocol()
    waits_for: str | None = None
    requires: str | None = None
    command: str | None = None
    result: str | None = None
    estimate_s: float | None = None

    @property
    def label(self) -> str:
        if self.command:
            return f'{self.result}: python -m {self.command}'
        return f'{self.dataset} {self.agent}' + (f' [{" + ".join(self.variants)}]' if self.variants else '')

    def waiting(self) -> str | None:
        """Why the cell may not run now, or None."""
        if self.waits_for:
            return self.waits_for
        if self.requires and not os.path.exists(os.path.join(REPO_ROOT, self.requires)):
            return f'needs {self.requires}'
        return None


def load_cells(path: str = CELLS_FILE) -> list[Cell]:
    """The campaign's cells from its YAML file; ValueError naming the cell and key for anything amiss
    (an unknown key, task, agent or variant, a command cell without result or estimate)."""
    with open(path) as f:
        doc = yaml.safe_load(f)
    defaults = doc.get('defaults') or {}
    unknown = sorted(set(defaults) - set(PROTOCOL_KEYS))
    if unknown:
        raise ValueError(f'{path}: unknown protocol keys {unknown} in defaults; valid: {", ".join(PROTOCOL_KEYS)}')
    cells = []
    for i, raw in enumerate(doc.get('cells') or []):
        where = f'{path}: cell {i + 1} ({raw})'
        unknown = sorted(set(raw) - set(CELL_KEYS) - set(PROTOCOL_KEYS))
        if unknown:
            raise ValueError(f'{where}: unknown keys {unknown}; valid: {", ".join(CELL_KEYS + PROTOCOL_KEYS)}')
        if 'stage' not in raw:
            raise ValueError(f'{where}: every cell needs a stage')
        proto = Protocol(**{**defaults, **{k: raw[k] for k in PROTOCOL_KEYS if k in raw}})
        if proto.matmul_precision not in MATMUL_PRECISIONS:
            raise ValueError(f'{where}: matmul_precision must be one of {MATMUL_PRECISIONS}')
        fields = {k: raw[k] for k in CELL_KEYS if k in raw and k != 'note'}
        fields['variants'] = tuple(fields.get('variants') or ())
        cell = Cell(protocol=proto, **fields)
        if cell.command:
            if not (cell.result and cell.estimate_s):
                raise ValueError(f'{where}: a command cell needs result and estimate_s')
        else:
            if not (cell.dataset and cell.agent):
                raise ValueError(f'{where}: a cell needs a dataset and an agent, or a command')
            task = tasks.get(cell.dataset)  # an unknown task raises, naming the valid ones
            bad = [v for v in cell.variants if v not in VARIANTS]
            if bad:
                raise ValueError(f'{where}: unknown variants {bad}; valid: {", ".join(VARIANTS)}')
            keys = set(cell.overrides).union(*(VARIANTS[v] for v in cell.variants))
            unknown = sorted(keys - registry.config_fields(cell.agent))  # an unknown agent raises here
            if unknown:
                raise ValueError(f'{where}: {cell.agent} has no config keys {unknown}')
            cell_specs(cell, task)  # a value its Config refuses raises, naming it
        cells.append(cell)
    return cells


# ---- what is recorded already --------------------------------------------------------------------

def load_records(dirs: list[str]) -> list[dict]:
    """Every JSON record in `dirs` (paper rows, datagen and benchmark records), each with its '_file'."""
    out = []
    for d in dict.fromkeys(dirs):
        for path in sorted(glob.glob(os.path.join(d, '*.json'))):
            try:
                with open(path) as f:
                    rec = json.load(f)
            except (OSError, json.JSONDecodeError):
                continue  # a record being written by another process, or not a record
            if isinstance(rec, dict):
                rec['_file'] = path
                out.append(rec)
    return out


def recorded_protocol(rec: dict) -> Protocol:
    """The Protocol a paper record was made under (older records: the defaults of fields they lack)."""
    rc = rec['run_config']
    limit = rec.get('campaign', {}).get('max_episode_steps')
    return Protocol(seeds=rec['seeds'], steps=rc['steps'], eval_interval=rc['eval_interval'],
                    eval_episodes=rc['eval_episodes'], final_eval_episodes=rc.get('final_eval_episodes', 0),
                    compute_dtype=rec.get('agent_config', {}).get('compute_dtype', 'float32'),
                    matmul_precision=rec.get('matmul_precision') or 'default', base_seed=rec.get('base_seed', 0),
                    max_episode_steps=limit)


def cell_specs(cell: Cell, task: tasks.Task) -> list[tuple[str | None, object]]:
    """(variant name or None, AgentSpec) of each lane group of a training cell."""
    base = dict(compute_dtype=cell.protocol.compute_dtype, **cell.overrides)
    if not cell.variants:
        return [(None, study.agent_spec(task, cell.agent, base))]
    return [(v, study.agent_spec(task, cell.agent, {**base, **VARIANTS[v]})) for v in cell.variants]


def matches(rec: dict, cell: Cell, variant: str | None, config: dict) -> bool:
    """Whether paper record `rec` is this cell's (variant's) result: the same dataset, agent and
    protocol, and the same agent config (`config`, JSON-plain). A record that has every field of
    `config` is judged by its config alone, whatever its variant's name (so a 'drop-in' record is the
    plain cell once drop-in is the default); an older record lacking fields must also carry the
    variant's name, and agree on the fields it has."""
    if not rec.get('benchmark', '').startswith('paper_') or 'run_config' not in rec:
        return False
    if (rec.get('dataset'), rec.get('agent')) != (cell.dataset, cell.agent):
        return False
    if recorded_protocol(rec) != cell.protocol:
        return False
    recorded = rec.get('agent_config', {})
    if set(config) <= set(recorded):
        return all(recorded[k] == v for k, v in config.items())
    return (rec.get('variant') or None) == variant and all(config[k] == v for k, v in recorded.items() if k in config)


def command_args(command: str) -> list[str]:
    """A recorded or declared command's words after `python -m`, without its --out."""
    words = shlex.split(command)
    if words[:2] == ['python', '-m']:
        words = words[2:]
    out, skip = [], False
    for w in words:
        if skip:
            skip = False
        elif w == '--out':
            skip = True
        elif not w.startswith('--out='):
            out.append(w)
    return out


def pending_variants(cell: Cell, records: list[dict]) -> list[str | None]:
    """The variants of a training cell (None: the agent's defaults) that no record holds yet; for a
    command cell [None] when no record of its command exists, else []."""
    if cell.command:
        want = command_args(cell.command)
        done = any(r.get('benchmark') == cell.result and isinstance(r.get('command'), str) and not r.get('partial')
                   and command_args(r['command']) == want for r in records)
        return [] if done else [None]
    task = tasks.get(cell.dataset)
    pending = []
    for v, spec in cell_specs(cell, task):
        config = study.recorded_config(spec)  # once per variant, not per record
        if not any(matches(r, cell, v, config) for r in records):
            pending.append(v)
    return pending


# ---- estimates ----------------------------------------------------------------------------------

def family(dataset: str) -> str:
    return dataset.split('-')[0]


def _lanes(rec: dict) -> int:
    return rec['seeds'] * len(rec.get('campaign', {}).get('group') or [None])


def scaled_seconds(rec: dict, work: float) -> float:
    """A paper record's compile plus its run (pre-training included) scaled to `work` lane-steps."""
    pre = rec.get('campaign', {}).get('pretrain_s', 0.0)
    return rec['compile_s'] + (rec['wall_s'] + pre) * work / (_lanes(rec) * rec['run_config']['steps'])


def run_estimate(cell: Cell, n_variants: int, records: list[dict], device: str | None) -> tuple[float, str]:
    """(seconds to compile and run the cell's pending variants, where the figure comes from)."""
    work = n_variants * cell.protocol.seeds * cell.protocol.steps
    paper = [r for r in records if r.get('benchmark', '').startswith('paper_') and r.get('compile_s') is not None
             and r.get('wall_s') and 'run_config' in r and r.get('versions', {}).get('platform') != 'cpu']
    tiers = [lambda r: (r['dataset'], r['agent']) == (cell.dataset, cell.agent),
             lambda r: (family(r['dataset']), r['agent']) == (family(cell.dataset), cell.agent),
             lambda r: r['dataset'] == cell.dataset]
    for tier in tiers:
        found = [r for r in paper if tier(r)]
        same = [r for r in found if r.get('versions', {}).get('device') == device]
        if found:
            # the slowest of the candidates per unit of work, so that the estimate errs long
            best = max(same or found, key=lambda r: scaled_seconds(r, work))
            return MARGIN * scaled_seconds(best, work), os.path.basename(best['_file'])
    measured = throughput_run_estimate(cell, n_variants, paper, records, device)
    if measured is not None:
        return measured
    d = FAMILY_DEFAULTS[family(cell.dataset)]
    return MARGIN * (d['compile_s'] + d['run_s'] * work / DEFAULT_WORK), f'{family(cell.dataset)} default'


def throughput_rows(dataset: str, records: list[dict], device: str | None) -> list[dict]:
    """The GPU env_throughput rows of the dataset's env with its default settings (`env`, e.g.
    'cube-single-v0', `default: true`, and the solver caps and contact slots the env has now: a
    row measured before either changed, or without its `solver` and `contact_slots`, prices nothing),
    those of this device kind where any exist."""
    env = tasks.get(dataset).dataset.env_name
    made = env_registry.make_env(env)
    solver, slots = env_registry.solver_limits(made), env_registry.contact_slots(made)
    found = [(r.get('versions', {}).get('device'), row) for r in records
             if r.get('benchmark', '').startswith('env_throughput') and r.get('versions', {}).get('platform') != 'cpu'
             for row in r.get('rows', []) if row.get('env') == env and row.get('default') and row.get('env_steps_per_s')
             and row.get('solver') == solver and row.get('contact_slots') == slots]
    same = [row for dev, row in found if dev == device]
    return same or [row for _, row in found]


def env_seconds(rows: list[dict], batch: int, env_steps: float) -> float:
    """Compile plus run seconds of `env_steps` env steps taken `batch` at a time, at the measured speed
    of the largest batch not above `batch` (else the smallest): the speed grows with the batch, so
    this errs long."""
    below = [r for r in rows if r['batch'] <= batch]
    row = max(below, key=lambda r: r['batch']) if below else min(rows, key=lambda r: r['batch'])
    return row['compile_s'] + env_steps / row['env_steps_per_s']


def throughput_run_estimate(cell: Cell, n_variants: int, paper: list[dict], records: list[dict],
                            device: str | None) -> tuple[float, str] | None:
    """For a dataset with no record of its own: the agent's training on any dataset (its cheapest
    record, `scaled_seconds`, which holds that dataset's evaluation too) and the cell's
    evaluation episodes at the env's measured speed. None without an env_throughput row or a record
    of the agent."""
    rows = throughput_rows(cell.dataset, records, device)
    mine = [r for r in paper if r['agent'] == cell.agent]
    mine = [r for r in mine if r.get('versions', {}).get('device') == device] or mine
    if not rows or not mine:
        return None
    p = cell.protocol
    lanes = n_variants * p.seeds
    best = min(mine, key=lambda r: scaled_seconds(r, lanes * p.steps))
    train_s = scaled_seconds(best, lanes * p.steps)
    env = tasks.get(cell.dataset).make_env()
    episode = p.max_episode_steps or env.max_episode_steps
    batch = lanes * env.num_tasks * p.eval_episodes  # one evaluation point's episodes, run side by side
    points = p.steps // p.eval_interval + 1
    final = lanes * env.num_tasks * p.final_eval_episodes * episode
    eval_s = env_seconds(rows, batch, points * batch * episode + final)
    return MARGIN * (train_s + eval_s), f'{os.path.basename(best["_file"])} + env_throughput'


def data_estimate(dataset: str, records: list[dict], device: str | None = None) -> float:
    """Seconds to generate a dataset that is on no disk: its datagen record, else its rows at the env's
    measured speed (all episodes side by side), else the family default."""
    recipe = tasks.get(dataset).dataset
    times = [row['seconds_total'] for r in records if r.get('benchmark', '').startswith('datagen')
             for row in r.get('rows', []) if row.get('dataset') == recipe.name and row.get('seconds_total')
             and r.get('versions', {}).get('platform') != 'cpu']
    if times:
        return MARGIN * max(times)
    rows = throughput_rows(dataset, records, device)
    if rows:
        episodes = recipe.num_episodes + recipe.num_episodes // 10  # the train file and the validation file
        return MARGIN * env_seconds(rows, episodes, episodes * recipe.episode_length)
    return MARGIN * FAMILY_DEFAULTS[family(dataset)]['data_s']


def on_disk(dataset: str) -> bool:
    return store.find(tasks.get(dataset).dataset.name)[0] is not None


def estimate(cell: Cell, n_variants: int, records: list[dict], device: str | None,
             generated: set[str]) -> tuple[float, str]:
    """(seconds the cell's pending part will take, the source of the figure)."""
    if cell.command:
        return float(cell.estimate_s), 'declared'
    seconds, source = run_estimate(cell, n_variants, records, device)
    if cell.dataset not in generated and not on_disk(cell.dataset):
        seconds += data_estimate(cell.dataset, records, device)
        source += ' + dataset generation'
    return seconds, source


# ---- running ------------------------------------------------------------------------------------

@dataclasses.dataclass
class Loaded:
    """The dataset loaded last, kept while the next cells use the same one."""

    key: tuple
    task: tasks.Task
    env: object
    ds: object
    data: dict


def load_data(cell: Cell, last: Loaded | None) -> Loaded:
    key = (cell.dataset, cell.protocol.max_episode_steps)
    if last is not None and last.key == key:
        return last
    task, env, ds, source = study.load(cell.dataset, cell.protocol.max_episode_steps)
    return Loaded(key, task, env, ds, study.dataset_file(task, source))


def result_name(cell: Cell, variant: str | None) -> str:
    """paper_<dataset>_<agent>[_<variant>]_<protocol slug>: campaign records never overwrite a record of
    another protocol."""
    v = '' if variant is None else '_' + variant.replace(' ', '-')
    return f'paper_{cell.dataset}_{cell.agent}{v}_{cell.protocol.slug()}'


def run_training_cell(cell: Cell, variants: list[str | None], loaded: Loaded, out_dir: str) -> list[dict]:
    """Train and evaluate the cell's pending variants as one group; write and return their records."""
    p = cell.protocol
    set_matmul_precision(p.matmul_precision)
    rc = study.run_config(loaded.task, p)
    named = dict(cell_specs(cell, loaded.task))
    specs = [named[v] for v in variants]
    run = study.run_variants(specs, loaded.env, loaded.ds, rc, p.seeds, p.base_seed)
    records = []
    for v, spec, result in zip(variants, specs, run.results):
        rec = study.paper_record(loaded.task, loaded.data, spec, v, rc, p.seeds, p.base_seed, p.matmul_precision,
                                 loaded.env, run.mesh, result, run.compile_s, run.wall_s, len(variants) * p.seeds)
        rec['campaign'] = dict(stage=cell.stage, cell=cell.label, group=list(variants),
                               overrides={**cell.overrides, **(VARIANTS[v] if v else {})},
                               pretrain_s=round(run.pretrain_s, 2), max_episode_steps=p.max_episode_steps)
        rec['_file'] = write_result(result_name(cell, v), [], extra=rec, out_dir=out_dir)
        records.append(rec)
    return records


def run_command_cell(cell: Cell, out_dir: str, timeout_s: float) -> list[dict]:
    """`python -m <command> --out TMP` from the repository root, killed after `timeout_s`; its record
    is kept as <result>_<device>.json in `out_dir`. The child takes GPU memory as it needs it
    (XLA_PYTHON_CLIENT_PREALLOCATE=false, as main() runs the campaign itself), so it finds what the
    training cells before it left. A killed command's record, as far as it got (the benchmarks write
    theirs after every row), is kept with `partial: true` and `killed_after_s`: its rows count for the
    estimates, and the cell stays pending."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, '-m', *shlex.split(cell.command), '--out', tmp]
        env = {**os.environ, 'XLA_PYTHON_CLIENT_PREALLOCATE': 'false'}
        t0, killed = time.monotonic(), None
        try:
            subprocess.run(cmd, cwd=REPO_ROOT, check=True, timeout=timeout_s, env=env)
        except subprocess.TimeoutExpired:
            killed = time.monotonic() - t0
        except subprocess.CalledProcessError as e:  # its message would name this machine's paths
            raise RuntimeError(f'{cell.command} exited with status {e.returncode}') from None
        made = sorted(glob.glob(os.path.join(tmp, '*.json')))
        if killed is not None and not made:
            raise RuntimeError(f'{cell.command} was killed after {killed:.0f} s, before it wrote a record')
        if len(made) != 1:
            raise RuntimeError(f'{cell.command} wrote {len(made)} records, expected 1')
        with open(made[0]) as f:
            rec = json.load(f)
        # the command as typed in the repository root, without the temporary directory
        rec.update(benchmark=cell.result, command=f'python -m {cell.command}',
                   campaign=dict(stage=cell.stage, cell=cell.label))
        if killed is not None:
            rec.update(partial=True, killed_after_s=round(killed))
        rows = rec.pop('rows')
        rec['_file'] = write_result(cell.result, rows, extra=rec, out_dir=out_dir)
        rec['rows'] = rows  # the estimates of later cells read them
    return [rec]


def summary(rec: dict) -> str:
    if rec.get('partial'):
        return f'{len(rec.get("rows", []))} rows before it was killed after {rec["killed_after_s"]} s'
    if 'reported_mean' in rec:
        return f'{100 * rec["reported_mean"]:.1f} ± {100 * rec["reported_std"]:.1f}'
    return os.path.basename(rec['_file'])


@dataclasses.dataclass
class Line:
    """A cell's line in the printed table."""

    cell: Cell
    status: str
    estimate_s: float | None = None
    source: str = ''
    actual_s: float | None = None
    result: str = ''


def plan(cells: list[Cell], records: list[dict], device: str | None) -> list[tuple[Cell, list, float, str]]:
    """(cell, pending variants, estimate, source) of every cell not done yet, waiting ones included."""
    out, generated = [], set()
    for cell in cells:
        pending = pending_variants(cell, records)
        if not pending:
            continue
        seconds, source = estimate(cell, len(pending), records, device, generated)
        if cell.dataset:
            generated.add(cell.dataset)  # one generation serves every later cell of the dataset
        out.append((cell, pending, seconds, source))
    return out


def run_campaign(cells: list[Cell], budget_s: float, out_dir: str, results_dirs: list[str],
                 clock=time.monotonic, fill: bool = False) -> list[Line]:
    """Run the pending cells in order while each one's estimate fits the budget; returns every
    cell's line (done cells included). The first cell that does not fit ends the sitting, unless
    `fill`: then it is passed over and later cells that fit what is left still run, in order."""
    start = clock()
    records = load_records(results_dirs + [out_dir])
    device = _device()
    lines, generated, loaded, stopped = [], set(), None, None
    for cell in cells:
        pending = pending_variants(cell, records)
        if not pending:
            lines.append(Line(cell, 'done'))
            continue
        wait = cell.waiting()
        seconds, source = estimate(cell, len(pending), records, device, generated)
        if wait:
            lines.append(Line(cell, f'waiting: {wait}', seconds, source))
            continue
        left = budget_s - (clock() - start)
        if stopped or seconds > left:
            why = stopped or f'did not fit ({left:.0f} s left)'
            stopped = None if fill else why
            lines.append(Line(cell, f'pending: {why}', seconds, source))
            continue
        print(f'\n== stage {cell.stage}: {cell.label} (estimate {seconds:.0f} s from {source}; {left:.0f} s left)',
              flush=True)
        t0 = clock()
        try:
            if cell.command:
                made = run_command_cell(cell, out_dir, timeout_s=left)
            else:
                loaded = load_data(cell, loaded)
                generated.add(cell.dataset)
                made = run_training_cell(cell, pending, loaded, out_dir)
        except Exception as e:  # noqa: BLE001  (a failed cell is reported; the campaign goes on)
            traceback.print_exc()
            lines.append(Line(cell, f'failed: {type(e).__name__}: {e}'[:160], seconds, source, clock() - t0))
            continue
        records += made
        result = '; '.join(f'{r.get("variant") or cell.agent or "record"}: {summary(r)}' for r in made)
        status = 'killed' if any(r.get('partial') for r in made) else 'ran'
        lines.append(Line(cell, status, seconds, source, clock() - t0, result))
        print(f'== {cell.label}: {result} in {clock() - t0:.0f} s', flush=True)
    return lines


def _device() -> str:
    import jax

    return jax.devices()[0].device_kind


def print_lines(lines: list[Line]) -> None:
    rows = [dict(stage=ln.cell.stage, cell=ln.cell.label, status=ln.status,
                 estimate_s=None if ln.estimate_s is None else round(ln.estimate_s),
                 actual_s=None if ln.actual_s is None else round(ln.actual_s), result=ln.result, source=ln.source)
            for ln in lines]
    print_table(rows, ['stage', 'cell', 'status', 'estimate_s', 'actual_s', 'result', 'source'])


def write_sitting(lines: list[Line], out_dir: str, budget_s: float, started: str) -> str:
    """The sitting's table as a record, campaign_sitting_<start time>_<device>.json in `out_dir`: each
    cell's status, estimate, its source and the seconds it took (how good the estimates are)."""
    cells = [dict(stage=ln.cell.stage, cell=ln.cell.label, status=ln.status, estimate_s=ln.estimate_s,
                  source=ln.source, actual_s=ln.actual_s, result=ln.result) for ln in lines]
    return write_result(f'campaign_sitting_{started}', cells, extra=dict(budget_s=budget_s), out_dir=out_dir)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--budget-s', type=float, default=540,
                   help='seconds this sitting may take; no cell starts whose estimate does not fit what is left '
                        '(default %(default)s: one 10-minute GPU call with room to copy the results back)')
    p.add_argument('--out', default=RESULTS_DIR, help='where the new records go (default benchmarks/results)')
    p.add_argument('--results', nargs='+', default=[RESULTS_DIR],
                   help='directories of records that count as done (default benchmarks/results; --out always counts)')
    p.add_argument('--cells', default=CELLS_FILE, help='the campaign file (default experiments/campaign.yaml)')
    p.add_argument('--stages', nargs='+', type=int, default=None, help='only these stages (default: all)')
    p.add_argument('--fill', action='store_true',
                   help='pass over a cell that does not fit and run the later ones that do (default: the first '
                        'cell that does not fit ends the sitting, so the order holds)')
    p.add_argument('--plan', action='store_true', help='print the pending cells and their estimates, run nothing')
    args = p.parse_args(argv)
    # the GPU memory as the cells need it, not 75 % of it when JAX starts: a command cell's child
    # process needs what the training cells did not use (run_command_cell)
    os.environ.setdefault('XLA_PYTHON_CLIENT_PREALLOCATE', 'false')
    try:
        cells = load_cells(args.cells)
    except (OSError, ValueError) as e:
        p.exit(2, f'error: {e}\n')
    if args.stages:
        cells = [c for c in cells if c.stage in args.stages]
    os.makedirs(args.out, exist_ok=True)
    if args.plan:
        records = load_records(args.results + [args.out])
        rows = [dict(stage=c.stage, cell=c.label, pending=', '.join(v or 'defaults' for v in pend),
                     status=c.waiting() or 'pending', estimate_s=round(s), source=src)
                for c, pend, s, src in plan(cells, records, _device())]
        print_table(rows, ['stage', 'cell', 'pending', 'status', 'estimate_s', 'source']) if rows else print(
            'every cell is done')
        runnable = sum(r['estimate_s'] for r in rows if r['status'] == 'pending')
        print(f'\n{len(rows)} cells not done; the runnable ones need about {runnable / 60:.0f} min')
        return
    enable_compilation_cache()
    started = time.strftime('%Y%m%dT%H%MZ', time.gmtime())
    lines = run_campaign(cells, args.budget_s, args.out, args.results, fill=args.fill)
    write_sitting(lines, args.out, args.budget_s, started)
    print()
    print_lines(lines)


if __name__ == '__main__':
    main()
