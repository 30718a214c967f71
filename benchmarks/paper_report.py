"""Tables and success-curve plots from the paper-row and ablation results in benchmarks/results/.

Reads every paper_<dataset>_<agent>[_<variant>]_<device>.json and
ablations_<dataset>_<device>.json, writes benchmarks/results/paper_table.md (the README quotes
it), one plot per dataset, benchmarks/results/plots/paper_<dataset>.png (mean ± std over seeds
of each agent's and variant's curve), and one per ablation study, plots/ablations_<dataset>.png.

  python -m benchmarks.paper_report
"""

from __future__ import annotations

import argparse
import glob
import json
import os

import numpy as np

from benchmarks.ablations import VARIANTS
from benchmarks.common import RESULTS_DIR

from hgr_mjx import pipeline
from hgr_mjx.files import atomic_output

REPO_ROOT = os.path.dirname(os.path.dirname(RESULTS_DIR))

# Table 1 of the paper (success %, OGBench's protocol); GCBC and HIQL are OGBench's own numbers.
PUBLISHED = {
    'pointmaze-medium-navigate': dict(gcbc='9 ± 6', hiql='79 ± 5', method='98'),
    'pointmaze-large-stitch': dict(gcbc='7 ± 5', hiql='13 ± 6', method='23'),
    'antmaze-medium-explore': dict(gcbc='2 ± 1', hiql='37 ± 10', method='47'),
    'antmaze-large-explore': dict(gcbc='0 ± 0', hiql='4 ± 5', method='22'),
    # not in the paper's table: OGBench's HIQL row, the AntMaze sanity anchor
    'antmaze-large-navigate': dict(gcbc='24 ± 2', hiql='91 ± 2'),
}
AGENTS = ('gcbc', 'hiql', 'hiql-contrastive')
ABLATION_ORDER = {name: i for i, name in enumerate(VARIANTS)}  # the sweep's order; unknown names last


def load(results_dir: str, prefix: str) -> list[dict]:
    out = []
    for path in sorted(glob.glob(os.path.join(results_dir, f'{prefix}_*.json'))):
        with open(path) as f:
            rec = json.load(f)
        rec['_file'] = os.path.relpath(path, REPO_ROOT)
        out.append(rec)
    return out


def pct(mean: float, std: float) -> str:
    return f'{100 * mean:.1f} ± {100 * std:.1f}'


def label(run: dict) -> str:
    """The run's row name: its agent, and its variant (paper_runs --variant) in brackets."""
    return run['agent'] + (f' ({run["variant"]})' if run.get('variant') else '')


def ordered(runs: list[dict], dataset: str) -> list[tuple[str, dict | None]]:
    """(label, run or None if not run) for the three agents, then the dataset's variant runs. An
    agent's longest run is its row; its shorter runs follow it, labelled with their steps."""
    out = []
    for a in AGENTS:
        plain = sorted((r for r in runs if (r['dataset'], r['agent']) == (dataset, a) and not r.get('variant')),
                       key=lambda r: -r['run_config']['steps'])
        out += [(a, plain[0] if plain else None)]
        out += [(f'{a} ({r["run_config"]["steps"] // 1000}k steps)', r) for r in plain[1:]]
    variants = sorted((r for r in runs if r['dataset'] == dataset and r.get('variant')), key=label)
    return out + [(label(r), r) for r in variants]


def paper_table(runs: list[dict]) -> str:
    datasets = sorted({r['dataset'] for r in runs})
    lines = ['| dataset | agent | steps | seeds | success (OGBench protocol) | final (ep./task) | '
             'published | compute dtype | device | file |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for d in datasets:
        for name, r in ordered(runs, d):
            pub = '-' if r is not None and r.get('variant') else PUBLISHED.get(d, {}).get(
                'method' if name == 'hiql-contrastive' else name, '-')
            if r is None:
                lines.append(f'| {d} | {name} | not run | | | | {pub} | | | |')
                continue
            final = (f"{pct(r['final_mean'], r['final_std'])} ({r['final_eval_episodes']})" if 'final_mean' in r
                     else '-')
            lines.append(f'| {d} | {name} | {r["run_config"]["steps"]:,} | {r["seeds"]} | '
                         f'{pct(r["reported_mean"], r["reported_std"])} | {final} | {pub} | '
                         f'{r["agent_config"].get("compute_dtype", "float32")} | {r["versions"]["device"]} | '
                         f'`{r["_file"]}` |')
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
    """One table per study: files of the same dataset, steps, seeds, base seed and compute dtype
    are merged (a study may be split over several calls), each row against the base (mean ± std
    over seeds of the per-seed difference). The pairing is by seed key (the same initial
    parameters, batches and evaluation episodes); another device changes only the float rounding,
    so rows from different devices still pair. Each row names its device. The pre-training
    accuracy is on each variant's own pairs (in-batch negatives: the other anchors' positives)."""
    lines = []
    for (dataset, steps, seeds, _, dtype), rows in ablation_studies(records).items():
        base = next((r for r, _ in rows if r['variant'] == 'base'), None)
        lines += [f'\n{dataset}, {seeds} seeds, {steps:,} steps, {dtype}:\n',
                  '| variant | success | vs base | per seed | pre-training accuracy | device | file |',
                  '| --- | --- | --- | --- | --- | --- | --- |']
        for r, rec in sorted(rows, key=lambda x: ABLATION_ORDER.get(x[0]['variant'], len(ABLATION_ORDER))):
            delta = ''
            if base is not None and r is not base:  # paired over seeds: every variant runs the same seed keys
                diff = 100 * (np.asarray(r['reported_per_seed']) - np.asarray(base['reported_per_seed']))
                delta = f'{diff.mean():+.1f} ± {diff.std():.1f}'
            seeds_txt = ', '.join(f'{100 * v:.0f}' for v in r['reported_per_seed'])
            acc = r.get('pretrain_metrics', {}).get('rep/accuracy')
            acc_txt = '-' if acc is None else f'{np.mean(acc):.3f}'
            lines.append(f'| {r["variant"]} | {pct(r["reported_mean"], r["reported_std"])} | {delta} | {seeds_txt} | '
                         f'{acc_txt} | {rec["versions"]["device"]} | `{rec["_file"]}` |')
    return '\n'.join(lines)


def _draw_curves(ax, runs: list[tuple[str, dict]]) -> None:
    """Mean ± std band over seeds of each (label, run)'s overall success curve."""
    for label, r in runs:
        steps = np.asarray(r['eval_steps'])
        curves = 100 * np.asarray(r['overall_success'])  # (S, P)
        mean, std = curves.mean(0), curves.std(0)
        ax.plot(steps, mean, label=f'{label} ({r["seeds"]} seeds)')
        ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
    ax.set(xlabel='training step', ylabel='success (%)', ylim=(0, 100))
    ax.grid(alpha=0.3)
    ax.legend(loc='upper left', fontsize=7)


def _save(fig, path: str) -> str:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=120, format='png')
    plt.close(fig)
    return path


def _figure(panels: int, width: float = 5.5):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, panels, figsize=(width * panels, 3.6), squeeze=False)
    return fig, axes[0]


def _curves_plot(path: str, title: str, runs: list[tuple[str, dict]]) -> str:
    """One panel of success curves (mean ± std over seeds), written atomically."""
    fig, (ax,) = _figure(1)
    _draw_curves(ax, runs)
    ax.set_title(title)
    return _save(fig, path)


# the ablation plot's panels: each family of variants beside the base
ABLATION_PANELS = {
    'horizon H': ('H=5', 'H=10', 'H=50', 'H=100'),
    'rep_dim': ('rep_dim=32', 'rep_dim=64'),
    'encoders, negatives': ('fine-tuned encoders', 'in-batch negatives'),
    'pre-training steps': ('pretrain 5k steps', 'pretrain 100k steps'),
}


def _ablation_plot(path: str, title: str, rows: list[dict], eval_steps: tuple[int, ...], seeds: int) -> str:
    by = {r['variant']: dict(r, eval_steps=eval_steps, seeds=seeds) for r in rows}
    panels = [(name, [v for v in ('base',) + vs if v in by]) for name, vs in ABLATION_PANELS.items()]
    panels = [(n, vs) for n, vs in panels if len(vs) > 1]
    fig, axes = _figure(max(1, len(panels)), width=4.2)
    for ax, (name, variants) in zip(axes, panels):
        _draw_curves(ax, [(v, by[v]) for v in variants])
        ax.set_title(f'{title}: {name}', fontsize=9)
    return _save(fig, path)


def plot(runs: list[dict], checks: list[dict], ablations: list[dict], plots_dir: str) -> list[str]:
    """One plot per dataset (the three agents), one per compute-dtype check beside the paper run
    of the same dataset and agent, and one per ablation study (a panel per family of variants)."""
    paths = []
    for (dataset, _, seeds, _, _), rows in ablation_studies(ablations).items():
        rc = rows[0][1]['run_config']
        eval_steps = pipeline.RunConfig(**dict(rc, report_steps=tuple(rc['report_steps']))).eval_steps
        paths.append(_ablation_plot(os.path.join(plots_dir, f'ablations_{dataset}.png'), dataset,
                                    [r for r, _ in rows], eval_steps, seeds))
    for d in sorted({r['dataset'] for r in runs}):
        chosen = [(name, r) for name, r in ordered(runs, d) if r is not None]
        paths.append(_curves_plot(os.path.join(plots_dir, f'paper_{d}.png'), d, chosen))
    for c in checks:
        ref = [(f'{r["agent"]}, {r["agent_config"].get("compute_dtype", "float32")}', r) for r in runs
               if (r['dataset'], r['agent']) == (c['dataset'], c['agent']) and not r.get('variant')]
        pair = ref + [(f'{c["agent"]}, {c["agent_config"]["compute_dtype"]}', c)]
        paths.append(_curves_plot(os.path.join(plots_dir, f'compute_dtype_{c["dataset"]}_{c["agent"]}.png'),
                                  f'{c["dataset"]}: compute dtype', pair))
    return paths


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--results', default=RESULTS_DIR)
    args = p.parse_args()
    runs = load(args.results, 'paper')
    ablations = load(args.results, 'ablations')
    text = '## Paper rows\n\n' + paper_table(runs) + '\n\n## Ablations\n' + (ablation_table(ablations) or '\nnone yet')
    path = os.path.join(args.results, 'paper_table.md')
    with atomic_output(path) as tmp:
        with open(tmp, 'w') as f:
            f.write(text + '\n')
    plots = plot(runs, load(args.results, 'compute_dtype_check'), ablations, os.path.join(args.results, 'plots'))
    print(text)
    print('\nwrote', path, *plots)


if __name__ == '__main__':
    main()
