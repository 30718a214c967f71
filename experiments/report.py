"""docs/results.md and its plots, generated from the paper-row, ablation and representation records in
benchmarks/results/.

Reads every paper_<dataset>_<agent>[_<variant>]_<device>.json, ablations_<dataset>[_<tag>]_<device>.json and
representations_<dataset>[_<tag>]_<device>.json.
Every success number is labelled with the protocol that made it (steps, seeds, report points,
episodes per task, compute dtype, matmul precision where not JAX's default), and beside it OGBench's
published number, which is under OGBench's protocol (1M steps, 8 seeds, report at 800k/900k/1M).
Plots go to docs/plots/: one per dataset (mean ± std over seeds of each row's curve) and one per
ablation study.

  python -m experiments.report
"""

from __future__ import annotations

import argparse
import glob
import json
import os

import numpy as np

from experiments.ablations import VARIANTS
from hgr_mjx import plots, study, tasks
from hgr_mjx.files import atomic_output
from hgr_mjx.records import REPO_ROOT, RESULTS_DIR, protocol_label, steps_label

DOCS_DIR = os.path.join(REPO_ROOT, 'docs')

# OGBench's numbers (spec: OGBench paper, 1M steps, 8 seeds) for its six agents; the paper's
# Table 1 for its method (hiql-contrastive).
PUBLISHED = {
    'pointmaze-medium-navigate': dict(gcbc='9 ± 6', gcivl='63 ± 6', gciql='53 ± 8', qrl='82 ± 5', crl='29 ± 7', hiql='79 ± 5', method='98'),
    'pointmaze-large-stitch': dict(gcbc='7 ± 5', gcivl='12 ± 6', gciql='31 ± 2', qrl='84 ± 15', crl='0 ± 0', hiql='13 ± 6', method='23'),
    'antmaze-medium-explore': dict(gcbc='2 ± 1', gcivl='19 ± 3', gciql='13 ± 2', qrl='1 ± 1', crl='3 ± 2', hiql='37 ± 10', method='47'),
    'antmaze-large-explore': dict(gcbc='0 ± 0', gcivl='10 ± 3', gciql='0 ± 0', qrl='0 ± 0', crl='0 ± 0', hiql='4 ± 5', method='22'),
    'antmaze-large-navigate': dict(gcbc='24 ± 2', gcivl='16 ± 5', gciql='34 ± 4', qrl='75 ± 6', crl='83 ± 4', hiql='91 ± 2'),
    'antmaze-giant-navigate': dict(gcbc='0 ± 0', gcivl='0 ± 0', gciql='0 ± 0', qrl='14 ± 3', crl='16 ± 3', hiql='65 ± 5'),
    'cube-single-play': dict(gcbc='6 ± 2', gcivl='53 ± 4', gciql='68 ± 6', qrl='5 ± 1', crl='19 ± 2', hiql='15 ± 3', method='23'),
    'cube-double-play': dict(gcbc='1 ± 1', gcivl='36 ± 3', gciql='40 ± 5', qrl='1 ± 0', crl='10 ± 2', hiql='6 ± 2', method='6'),
    'antsoccer-arena-stitch': dict(gcbc='24 ± 8', gcivl='21 ± 3', gciql='2 ± 0', qrl='1 ± 1', crl='1 ± 0', hiql='15 ± 1', method='1'),
    'antsoccer-medium-navigate': dict(gcbc='2 ± 0', gcivl='4 ± 1', gciql='7 ± 1', qrl='2 ± 2', crl='3 ± 1', hiql='13 ± 2', method='0'),
    'humanoidmaze-medium-navigate': dict(gcbc='8 ± 2', gcivl='24 ± 2', gciql='27 ± 2', qrl='21 ± 8', crl='60 ± 4', hiql='89 ± 2'),
    'humanoidmaze-giant-stitch': dict(gcbc='0 ± 0', gcivl='0 ± 0', gciql='0 ± 0', qrl='0 ± 0', crl='0 ± 0', hiql='3 ± 2', method='2'),
}
AGENTS = ('gcbc', 'gcivl', 'gciql', 'qrl', 'crl', 'hiql', 'hiql-contrastive')
OGBENCH_AGENTS = AGENTS[:6]  # the six-agent table's columns
ABLATION_ORDER = {name: i for i, name in enumerate(['base', 'H=5', 'H=10', 'H=50', 'H=100', 'rep_dim=32', 'rep_dim=64',
                                                    'drop-in', 'drop-in rep_dim=64', 'literal', 'literal rep_dim=64',
                                                    'cross-trajectory', 'drop-in cross-trajectory',
                                                    'literal cross-trajectory', 'fine-tuned encoders',
                                                    'in-batch negatives', 'pretrain 5k steps', 'pretrain 100k steps'])}
ABLATION_PANELS = {  # the ablation plot's panels: each family of variants beside the base
    'horizon H': ('H=5', 'H=10', 'H=50', 'H=100'),
    'rep_dim': ('rep_dim=32', 'rep_dim=64'),
    'inputs': ('rep_dim=64', 'drop-in', 'drop-in rep_dim=64', 'literal', 'literal rep_dim=64'),
    'cross-trajectory positives': ('cross-trajectory', 'drop-in', 'drop-in cross-trajectory', 'literal',
                                   'literal cross-trajectory'),
    'encoders, negatives': ('fine-tuned encoders', 'in-batch negatives'),
    'pre-training steps': ('pretrain 5k steps', 'pretrain 100k steps'),
}
assert set(VARIANTS) <= set(ABLATION_ORDER), 'a new ablation variant needs its place in the report'


def load(results_dir: str, prefix: str) -> list[dict]:
    out = []
    for path in sorted(glob.glob(os.path.join(results_dir, f'{prefix}_*.json'))):
        with open(path) as f:
            rec = json.load(f)
        rec['_file'] = os.path.relpath(path, REPO_ROOT)
        if rec.get('benchmark', '').startswith('paper_'):
            rec['recorded_variant'] = rec.get('variant')
            rec['names'] = config_names(rec)
            rec['variant'] = rec['names'][0] if rec['names'] else rec.get('variant')
        out.append(rec)
    return out


# recorded values that an older revision named otherwise: `inputs` was 'observations' or precomputed
# 'codes' (both the literal reading) before the two readings had names
LEGACY_VALUES = {'inputs': {'observations': 'literal', 'codes': 'literal'}}


def config_names(rec: dict) -> list[str | None]:
    """The names under which today's code makes `rec`'s agent config, on every field the record has:
    None (the agent's defaults), then the `VARIANTS` whose overrides are all fields of the record, its
    own name first. A record is thus labelled by what it ran, not by the default of its revision: a
    'drop-in' record is the plain row once drop-in is the default. [] when today's code makes it under
    no name (an unknown agent or dataset, changed fields, or a name of another study on an older
    record that lacks fields)."""
    own = rec.get('variant') or None
    try:
        task = tasks.get(rec['dataset'])
        recorded = {k: LEGACY_VALUES[k].get(v, v) if k in LEGACY_VALUES else v
                    for k, v in rec.get('agent_config', {}).items()}
        base = {'compute_dtype': recorded.get('compute_dtype', 'float32')}
        default = study.recorded_config(study.agent_spec(task, rec['agent'], base))
    except (KeyError, ValueError):
        return []
    if own is not None and own not in VARIANTS and not set(default) <= set(recorded):
        return []
    names = [None] + ([own] if own in VARIANTS else []) + [n for n in VARIANTS if n not in ('base', own)]
    found = []
    for name in names:
        overrides = VARIANTS.get(name, {})
        if not set(overrides) <= set(recorded):
            continue
        cfg = default if name is None else study.recorded_config(study.agent_spec(task, rec['agent'],
                                                                                  {**base, **overrides}))
        if all(cfg[k] == v for k, v in recorded.items() if k in cfg):
            found.append(name)
    return found


def pct(mean: float, std: float) -> str:
    return f'{100 * mean:.1f} ± {100 * std:.1f}'


def protocol(rec: dict, dtype: str | None = None) -> str:
    """The protocol label of a record (older records carry no label of their own)."""
    rc = rec['run_config']
    dtype = dtype or rec.get('compute_dtype') or rec.get('agent_config', {}).get('compute_dtype', 'float32')
    label = protocol_label(rc['steps'], rec['seeds'], rc['report_steps'], rc['eval_episodes'], dtype)
    precision = rec.get('matmul_precision', 'default')
    return label + ('' if precision in (None, 'default') else f', matmul {precision}')


def label(run: dict) -> str:
    """The run's row name: its agent, and its variant in brackets."""
    return run['agent'] + (f' ({run["variant"]})' if run.get('variant') else '')


def ordered(runs: list[dict], dataset: str) -> list[tuple[str, dict]]:
    """(row name, run) for the agents in order, then the dataset's variant runs; an agent's longest
    run first, its shorter ones after it."""
    out = []
    for a in AGENTS:
        plain = sorted((r for r in runs if (r['dataset'], r['agent']) == (dataset, a) and not r.get('variant')),
                       key=lambda r: -r['run_config']['steps'])
        out += [(a, r) for r in plain]
    variants = sorted((r for r in runs if r['dataset'] == dataset and r.get('variant')), key=label)
    return out + [(label(r), r) for r in variants]


def published(dataset: str, agent: str) -> str:
    return PUBLISHED.get(dataset, {}).get('method' if agent == 'hiql-contrastive' else agent, '-')


def diagnostic(r: dict) -> str:
    """'code / value': the mean over seeds of the rank correlations of the pre-trained code and of
    the final value with minus the maze distance (diagnostics.py); '-' for what a record lacks."""
    code = r.get('pretrain_metrics', {}).get('diagnostic/rank_corr_code')
    value = r.get('diagnostic', {}).get('diagnostic/rank_corr_value')
    if code is None and value is None:
        return '-'
    return ' / '.join('-' if v is None else f'{np.mean(v):.2f}' for v in (code, value))


def paper_table(runs: list[dict]) -> str:
    lines = ['| dataset | agent | success % | protocol | final policy % (episodes/task) | published % | '
             'rank corr. code / value | device | revision | file |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for d in sorted({r['dataset'] for r in runs}):
        for name, r in ordered(runs, d):
            final = f"{pct(r['final_mean'], r['final_std'])} ({r['final_eval_episodes']})" if 'final_mean' in r else '-'
            pub = '-' if r.get('variant') else published(d, r['agent'])
            lines.append(f'| {d} | {name} | {pct(r["reported_mean"], r["reported_std"])} | {protocol(r)} | {final} | '
                         f'{pub} | {diagnostic(r)} | {r["versions"]["device"]} | {r.get("git_revision", "?")[:7]} | '
                         f'`{r["_file"]}` |')
    return '\n'.join(lines)


# what makes a generated dataset the same file across records: its recipe, seed, size and the statistics
# measured while it was made (run-to-run fields such as the generation time are left out)
DATA_KEYS = ('recipe', 'seed', 'num_train_episodes', 'num_val_episodes', 'success_steps_per_episode',
             'dribble_fraction', 'upright_fraction', 'stuck_events_per_episode', 'pick_place_cycles_per_episode',
             'oracle_success')


def _quality(name: str, expert: dict) -> str:
    """One expert's recorded quality, e.g. 'ant (ppo, 12.0M env steps): speed 2.09 m/s, healthy 0.95'."""
    q = expert.get('quality', {})
    parts = [f'{label} {q[k]:.2f}{unit}' for k, label, unit in (
        ('mean_speed_along_direction', 'speed', ' m/s'), ('success_fraction', 'success', ''),
        ('mean_ball_speed_to_goal', 'ball speed to goal', ' m/s'), ('healthy_fraction', 'healthy', ''))
        if k in q]
    steps = f', {expert["env_steps"] / 1e6:.1f}M env steps' if 'env_steps' in expert else ''
    return f'{name} ({expert.get("algorithm", "?")}{steps}): ' + (', '.join(parts) or 'no quality recorded')


def _data_stats(sidecar: dict) -> str:
    # soccer's success steps are goals scored (each draws a new goal); elsewhere, steps that ended at the goal
    unit = 'goals/episode' if 'dribble_fraction' in sidecar else 'success steps/episode'
    out = [f'{sidecar["num_train_episodes"]} episodes', f'{sidecar["success_steps_per_episode"]:.2f} {unit}']
    for key, label in (('dribble_fraction', 'dribbling'), ('upright_fraction', 'upright')):
        if key in sidecar:
            out.append(f'{label} {sidecar[key]:.2f}')
    return ', '.join(out)


def data_table(runs: list[dict]) -> str:
    """The data behind the paper rows whose datasets the project's own experts recorded (their sidecar
    names experts): per dataset and distinct file (DATA_KEYS), the agents run on it, the experts and
    their measured quality, and the data's statistics. Rows on one line were compared on the same file."""
    groups: dict[tuple, list[dict]] = {}
    for r in runs:
        sidecar = r.get('dataset_file', {}).get('sidecar') or {}
        if not sidecar.get('experts'):
            continue
        key = (r['dataset'], json.dumps({k: sidecar.get(k) for k in DATA_KEYS}, sort_keys=True))
        groups.setdefault(key, []).append(r)
    lines = ['| dataset | rows on this file | experts (measured quality) | data | made on |',
             '| --- | --- | --- | --- | --- |']
    for (dataset, _), rs in sorted(groups.items()):
        sidecar = rs[0]['dataset_file']['sidecar']
        names = sorted({label(r) for r in rs})
        experts = '; '.join(_quality(n, e) for n, e in sorted(sidecar['experts'].items()))
        lines.append(f'| {dataset} | {", ".join(names)} | {experts} | {_data_stats(sidecar)} | '
                     f'{sidecar.get("device", "?")} |')
    return '\n'.join(lines) if len(lines) > 2 else ''


READINGS = ('drop-in', 'drop-in cross-trajectory', 'literal cross-trajectory', 'drop-in rep_dim=64')
READING_DATASETS = ('pointmaze-large-stitch', 'antmaze-medium-explore', 'antmaze-large-explore')


def readings_table(runs: list[dict]) -> str:
    """hiql-contrastive's readings on the datasets where the paper claims its gains: per dataset and
    protocol the literal reading and each of `READINGS` (found by config, `config_names`), as mean ±
    std over seeds and its paired per-seed difference from the literal run (the same seed keys); then
    the mean over the datasets that have both, the number that chose the default reading."""
    def find(d, proto, name, seeds=None):
        return [r for r in runs if (r['dataset'], r['agent'], protocol(r)) == (d, 'hiql-contrastive', proto)
                and name in r.get('names', ()) and (seeds is None or len(r['reported_per_seed']) == seeds)]

    keys = sorted({(r['dataset'], protocol(r)) for r in runs if r['dataset'] in READING_DATASETS})
    lines = ['| dataset | protocol | literal | ' + ' | '.join(READINGS) + ' |',
             '| --- | --- | --- |' + ' --- |' * len(READINGS)]
    diffs: dict[str, list[np.ndarray]] = {v: [] for v in READINGS}
    for d, proto in keys:
        literal = find(d, proto, 'literal')
        if not literal:
            continue
        b = np.asarray(literal[0]['reported_per_seed'])
        cells = []
        for v in READINGS:
            mine = find(d, proto, v, len(b))
            if not mine:
                cells.append('–')
                continue
            diff = 100 * (np.asarray(mine[0]['reported_per_seed']) - b)
            diffs[v].append(diff)
            cells.append(f'{pct(mine[0]["reported_mean"], mine[0]["reported_std"])} ({diff.mean():+.1f} ± {diff.std():.1f})')
        lines.append(f'| {d} | {proto} | {pct(literal[0]["reported_mean"], literal[0]["reported_std"])} | '
                     + ' | '.join(cells) + ' |')
    if len(lines) == 2:
        return ''
    mean = []
    for v in READINGS:
        if diffs[v]:
            per_seed = np.mean(diffs[v], axis=0)  # the mean over datasets, seed by seed
            mean.append(f'{per_seed.mean():+.1f} ± {per_seed.std():.1f} ({len(diffs[v])} of {len(READING_DATASETS)})')
        else:
            mean.append('–')
    lines.append('| mean difference from literal, seeds paired (datasets) | | | ' + ' | '.join(mean) + ' |')
    return '\n'.join(lines)


def six_agents_table(runs: list[dict]) -> str:
    """OGBench's six agents side by side: per dataset and protocol one row, each cell ours (mean ± std
    over seeds) / OGBench's published number; the protocol column says how ours were made."""
    keys = sorted({(r['dataset'], protocol(r)) for r in runs if r['agent'] in OGBENCH_AGENTS and not r.get('variant')})
    lines = ['| dataset | protocol (ours) | ' + ' | '.join(a.upper() for a in OGBENCH_AGENTS) + ' |',
             '| --- | --- |' + ' --- |' * len(OGBENCH_AGENTS)]
    for d, proto in keys:
        cells = []
        for a in OGBENCH_AGENTS:
            mine = [r for r in runs if (r['dataset'], r['agent'], protocol(r)) == (d, a, proto) and not r.get('variant')]
            ours = pct(mine[0]['reported_mean'], mine[0]['reported_std']) if mine else '–'
            cells.append(f'{ours} / {published(d, a)}')
        lines.append(f'| {d} | {proto} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def ablation_studies(records: list[dict]) -> dict[tuple, list[tuple[dict, dict]]]:
    """(dataset, steps, seeds, base seed, compute dtype) -> [(variant row, its file's record)]."""
    studies: dict[tuple, list[tuple[dict, dict]]] = {}
    for rec in records:
        key = (rec['dataset'], rec['run_config']['steps'], rec['seeds'], rec.get('base_seed', 0),
               rec.get('compute_dtype', 'float32'))
        studies.setdefault(key, []).extend((r, rec) for r in rec['rows'])
    return studies


def ablation_table(records: list[dict]) -> str:
    """One table per study (files of the same dataset, steps, seeds, base seed and dtype merged), each
    row against the base as the mean ± std over seeds of the per-seed difference: every variant runs
    the same seed keys (initial parameters, batches, evaluation episodes)."""
    lines = []
    for key, rows in ablation_studies(records).items():
        dataset, rec0 = key[0], rows[0][1]
        base = next((r for r, _ in rows if r['variant'] == 'base'), None)
        lines += [f'\n{dataset}: {protocol(rec0, key[4])}\n',
                  '| variant | success % | vs base | per seed | rank corr. code / value | pre-training accuracy | device '
                  '| revision | file |', '| --- | --- | --- | --- | --- | --- | --- | --- | --- |']
        for r, rec in sorted(rows, key=lambda x: ABLATION_ORDER.get(x[0]['variant'], len(ABLATION_ORDER))):
            delta = ''
            if base is not None and r is not base:
                diff = 100 * (np.asarray(r['reported_per_seed']) - np.asarray(base['reported_per_seed']))
                delta = f'{diff.mean():+.1f} ± {diff.std():.1f}'
            acc = r.get('pretrain_metrics', {}).get('rep/accuracy')
            lines.append(f'| {r["variant"]} | {pct(r["reported_mean"], r["reported_std"])} | {delta} | '
                         f'{", ".join(f"{100 * v:.0f}" for v in r["reported_per_seed"])} | {diagnostic(r)} | '
                         f'{"-" if acc is None else f"{np.mean(acc):.3f}"} | {rec["versions"]["device"]} | '
                         f'{rec.get("git_revision", "?")[:7]} | `{rec["_file"]}` |')
    return '\n'.join(lines)


def representation_table(records: list[dict]) -> str:
    """One row per (record, pre-training variant): the diagnostic of the pre-trained code over seeds,
    the final pre-training accuracy, the join radius and the share of anchors with a join in reach
    (cross-trajectory positives), the pre-training's wall time, and what made it."""
    lines = ['| dataset | variant | rank corr. code | accuracy | join radius | join in reach | pre-training s | '
             'pre-training | data | device | revision | file |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for rec in sorted(records, key=lambda r: (r['dataset'], r['_file'])):
        for r in rec['rows']:
            c = r['pretrain_config']
            made = (f'{steps_label(c["steps"])} steps, batch {c["batch_size"]}, hidden {c["hidden_dims"]}, '
                    f'{rec["seeds"]} seeds')
            radius = f'{r["join_radius"]:.3g}' if 'join_radius' in r else '-'
            reach = f'{100 * r["cross_available"]:.0f} %' if 'cross_available' in r else '-'
            lines.append(f'| {rec["dataset"]} | {r["variant"]} | {r["rank_corr_mean"]:.2f} ± {r["rank_corr_std"]:.2f} | '
                         f'{r["accuracy"]:.3f} | {radius} | {reach} | {r["wall_s"]:.0f} | {made} | '
                         f'{_data(rec)} | {rec["versions"]["device"]} | '
                         f'{rec.get("git_revision", "?")[:7]} | `{rec["_file"]}` |')
    return '\n'.join(lines)


def _data(rec: dict) -> str:
    """Where a representation record's dataset came from, and its size when recorded."""
    source = {'user': 'a file given'}.get(rec.get('dataset_source', '?'), rec.get('dataset_source', '?'))
    return source + (f', {rec["dataset_episodes"]} episodes' if 'dataset_episodes' in rec else '')


def _draw_curves(ax, runs: list[tuple[str, dict]]) -> None:
    """Mean ± std band over seeds of each (label, run)'s overall success curve."""
    for name, r in runs:
        steps = np.asarray(r['eval_steps'])
        curves = 100 * np.asarray(r['overall_success'])  # (S, P)
        mean, std = curves.mean(0), curves.std(0)
        ax.plot(steps, mean, label=f'{name} ({r["seeds"]} seeds)')
        ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
    ax.set(xlabel='training step', ylabel='success (%)', ylim=(0, 100))
    ax.grid(alpha=0.3)
    ax.legend(loc='upper left', fontsize=7)


def write_plots(runs: list[dict], ablations: list[dict], plots_dir: str) -> list[str]:
    paths = []
    for d in sorted({r['dataset'] for r in runs}):
        fig, axes = plots.figure(size=(5.5, 3.6))
        _draw_curves(axes[0, 0], ordered(runs, d))
        axes[0, 0].set_title(d)
        paths.append(plots.save_figure(fig, os.path.join(plots_dir, f'paper_{d}.png')))
    for (dataset, *_), rows in ablation_studies(ablations).items():
        rc = rows[0][1]['run_config']
        eval_steps = list(range(0, rc['steps'] + 1, rc['eval_interval']))
        by = {r['variant']: dict(r, eval_steps=eval_steps, seeds=rows[0][1]['seeds']) for r, _ in rows}
        panels = [(n, [v for v in ('base',) + vs if v in by]) for n, vs in ABLATION_PANELS.items()]
        panels = [(n, vs) for n, vs in panels if len(vs) > 1]
        fig, axes = plots.figure(1, max(1, len(panels)), size=(4.2, 3.6))
        for ax, (name, variants) in zip(axes[0], panels):
            _draw_curves(ax, [(v, by[v]) for v in variants])
            ax.set_title(f'{dataset}: {name}', fontsize=9)
        paths.append(plots.save_figure(fig, os.path.join(plots_dir, f'ablations_{dataset}.png')))
    return paths


def results_markdown(runs: list[dict], ablations: list[dict], plot_paths: list[str], docs_dir: str,
                     representations: list[dict] = ()) -> str:
    figures = '\n'.join(f'![{os.path.basename(p)}]({os.path.relpath(p, docs_dir)})' for p in plot_paths)
    retired = sorted({r['variant'] for rec in ablations for r in rec['rows']} - set(VARIANTS))
    retired_note = (f'Variants no longer in `experiments/ablations.py` ({", ".join(retired)}) are records of the '
                    f'revision named in their row.' if retired else '')
    return '\n'.join([
        '# Results', '',
        'Generated by `python -m experiments.report` from `benchmarks/results/`; do not edit by hand.',
        'Every number is the mean ± std over seeds of the overall success (mean over the env\'s 5 tasks) at the',
        '"protocol" column\'s report points. "published" is under OGBench\'s protocol (1M steps, 8 seeds, report at',
        '800k/900k/1M, 50 episodes per task, float32): OGBench\'s numbers for its six agents, the paper\'s',
        'Table 1 for hiql-contrastive. A number here under a shorter protocol is not comparable to it one to one.',
        'The revision column names the commit that made the record; later code changes (samplers, losses) may',
        'move a number within its seed spread.', '',
        '## OGBench\'s six agents', '', 'Each cell: ours / OGBench\'s published number (its protocol: 1M steps, 8 '
        'seeds). "–": not run yet under that row\'s protocol.', '', six_agents_table(runs) if runs else 'none yet', '',
        '## Paper rows', '', paper_table(runs) if runs else 'none yet', '',
        '## The data of the project\'s own experts', '',
        'The ant, ball and humanoid datasets are recorded here by the project\'s experts with OGBench\'s recipe,',
        'not downloaded: they are not OGBench\'s files, so OGBench\'s numbers are context, not a baseline. The',
        'rows of one line below were trained on the same file (the same recipe, seed and measured statistics).', '',
        data_table(runs) or 'none yet', '',
        '## hiql-contrastive\'s readings', '',
        'The literal reading (phi\'(s) replaces s) against the drop-in reading (s kept, psi\'(g) for g; the default)',
        'and cross-trajectory positives, on the datasets where the paper claims its gains (campaign stage 2). Each',
        'cell: success % (mean ± std over seeds) and, in brackets, its per-seed difference from the literal run of',
        'the same protocol; the last line averages those differences over the datasets seed by seed: the drop-in',
        'column\'s is the number that chose the default reading (`docs/deviations.md`). Runs are found by their',
        'config, so a record made before the default changed stands under the reading it ran.', '',
        readings_table(runs) or 'none yet', '',
        '## Ablations (hiql-contrastive)', '', '`base` is the default of the study\'s revision: the literal reading in',
        'the studies recorded before drop-in became the default (`docs/deviations.md`).',
        ablation_table(ablations) or '\nnone yet', '', retired_note, '',
        '## Pre-trained representations (hiql-contrastive, before any RL)', '',
        'Spearman\'s rank correlation of phi\'(s) . psi\'(g) with minus the maze distance over all pairs of free '
        'cells (`hgr_mjx/diagnostics.py`), mean ± std over seeds; written by `experiments/representations.py`.', '',
        representation_table(list(representations)) if representations else 'none yet', '',
        '## Plots', '', figures, ''])


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--results', default=RESULTS_DIR, help='records to read (default benchmarks/results)')
    p.add_argument('--docs', default=DOCS_DIR, help='where results.md and plots/ go (default docs)')
    args = p.parse_args()
    runs, ablations = load(args.results, 'paper'), load(args.results, 'ablations')
    representations = load(args.results, 'representations')
    paths = write_plots(runs, ablations, os.path.join(args.docs, 'plots'))
    text = results_markdown(runs, ablations, paths, args.docs, representations)
    out = os.path.join(args.docs, 'results.md')
    with atomic_output(out) as tmp, open(tmp, 'w') as f:
        f.write(text)
    print(text)
    print('\nwrote', out, *paths)


if __name__ == '__main__':
    main()
