"""Run outputs: JSONL metrics, success curves and maze trajectory plots."""

from __future__ import annotations

import json
import os

import numpy as np

from hgr_mjx.envs import mazes


class MetricsWriter:
    """Appends one JSON object per line to metrics.jsonl; on resume, drops lines past `resume_step`."""

    def __init__(self, path: str, resume_step: int | None = None):
        self.path = path
        if resume_step is not None and os.path.exists(path):
            with open(path) as f:
                keep = [line for line in f if json.loads(line).get('step', 0) <= resume_step]
            with open(path + '.tmp', 'w') as f:
                f.writelines(keep)
            os.replace(path + '.tmp', path)
        elif resume_step is None and os.path.exists(path):
            os.remove(path)

    def write(self, record: dict) -> None:
        with open(self.path, 'a') as f:
            f.write(json.dumps({k: _plain(v) for k, v in record.items()}) + '\n')


def _plain(v):
    if isinstance(v, (np.ndarray, np.generic)) or hasattr(v, 'tolist'):
        return np.asarray(v).tolist()
    return v


def plot_success(path: str, steps: list[int], overall: np.ndarray, title: str) -> None:
    """Success against steps: mean over seeds with a +-1 std band. overall: (points, seeds)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    overall = np.asarray(overall, float)
    mean, std = overall.mean(1), overall.std(1)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(steps, 100 * mean, marker='o')
    ax.fill_between(steps, 100 * (mean - std), 100 * (mean + std), alpha=0.25)
    ax.set_xlabel('training step')
    ax.set_ylabel('success (%)')
    ax.set_ylim(-2, 102)
    ax.set_title(title, fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path + '.tmp.png', dpi=120)
    plt.close(fig)
    os.replace(path + '.tmp.png', path)


def plot_trajectories(path: str, maze_type: str, trajectories: np.ndarray, goals: np.ndarray,
                      success: np.ndarray, lengths: np.ndarray, title: str, per_task: int = 3) -> None:
    """Rollouts drawn on the maze: trajectories (T, E, L + 1, 2), goals (T, E, 2)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    walls = mazes.maze_map(maze_type)
    rows, cols = walls.shape
    fig, ax = plt.subplots(figsize=(0.6 * cols + 1, 0.6 * rows + 1))
    for i, j in np.argwhere(walls == 1):
        x, y = mazes.ij_to_xy(np.array([i, j]))
        ax.add_patch(plt.Rectangle((x - 2, y - 2), 4, 4, color='0.35'))
    colors = plt.cm.tab10(np.arange(trajectories.shape[0]))
    for t in range(trajectories.shape[0]):
        for e in range(min(per_task, trajectories.shape[1])):
            n = int(lengths[t, e]) + 1
            xy = trajectories[t, e, :n]
            ax.plot(xy[:, 0], xy[:, 1], color=colors[t], lw=1.2, alpha=0.9, ls='-' if success[t, e] else ':')
            ax.plot(*xy[0], 'o', color=colors[t], ms=4)
            ax.plot(*goals[t, e], '*', color=colors[t], ms=11, mec='k', mew=0.5)
    ax.set_xlim(-6, 4 * cols - 6)
    ax.set_ylim(-6, 4 * rows - 6)
    ax.invert_yaxis()  # row 0 at the top, as the map is printed
    ax.set_aspect('equal')
    ax.set_title(title + '\nsolid: success, dotted: failure; o start, * goal', fontsize=8)
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(path + '.tmp.png', dpi=110)
    plt.close(fig)
    os.replace(path + '.tmp.png', path)
