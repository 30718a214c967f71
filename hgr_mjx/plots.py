"""Plots of a run: success curves, rollouts and representations drawn on the maze. Each file is written atomically."""

from __future__ import annotations

import numpy as np

from hgr_mjx.envs.locomaze import maps
from hgr_mjx.files import atomic_output


def figure(rows: int = 1, cols: int = 1, size: tuple[float, float] = (5.0, 3.5)):
    """(fig, axes (rows, cols)) of a headless matplotlib figure; `size` is per panel."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt.subplots(rows, cols, figsize=(size[0] * cols, size[1] * rows), squeeze=False)


def save_figure(fig, path: str, dpi: int = 120) -> str:
    """Write `fig` as a PNG at `path` atomically and close it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format='png')
    plt.close(fig)
    return path


def plot_success(path: str, steps: list[int], overall: np.ndarray, title: str) -> None:
    """Success against steps: mean over seeds with a +-1 std band. overall: (points, seeds)."""
    overall = np.asarray(overall, float)
    mean, std = overall.mean(1), overall.std(1)
    fig, axes = figure()
    ax = axes[0, 0]
    ax.plot(steps, 100 * mean, marker='o')
    ax.fill_between(steps, 100 * (mean - std), 100 * (mean + std), alpha=0.25)
    ax.set_xlabel('training step')
    ax.set_ylabel('success (%)')
    ax.set_ylim(-2, 102)
    ax.set_title(title, fontsize=8)
    ax.grid(alpha=0.3)
    save_figure(fig, path)


def _draw_walls(ax, walls: np.ndarray) -> None:
    import matplotlib.pyplot as plt

    for i, j in np.argwhere(walls == 1):
        x, y = maps.ij_to_xy(np.array([i, j]))
        ax.add_patch(plt.Rectangle((x - 2, y - 2), 4, 4, color='0.35'))


def _maze_axes(ax, walls: np.ndarray) -> None:
    rows, cols = walls.shape
    ax.set_xlim(-6, 4 * cols - 6)
    ax.set_ylim(-6, 4 * rows - 6)
    ax.invert_yaxis()  # row 0 at the top, as the map is printed
    ax.set_aspect('equal')
    ax.set_xticks([])
    ax.set_yticks([])


def plot_representation(path: str, maze_type: str, matrices: dict, goals: np.ndarray, corr: dict,
                        title: str) -> None:
    """For each score (rows) and goal cell (columns): the score of every free cell as a state
    toward that goal, over the maze. matrices: {name: (C, C)} over the maze's free cells (state,
    goal); goals: free-cell indices; corr: {name: rank correlation} for the row titles."""
    tables = maps.maze_tables(maze_type)
    walls = tables.walls
    rows, cols = walls.shape
    fig, axes = figure(len(matrices), len(goals), size=(0.45 * cols + 1, 0.45 * rows + 0.8))
    x0, y0 = maps.ij_to_xy(np.array([0, 0])) - 2
    extent = (x0, x0 + 4 * cols, y0 + 4 * rows, y0)
    for r, (name, mat) in enumerate(matrices.items()):
        mat = np.asarray(mat, np.float64)
        for c, g in enumerate(goals):
            ax = axes[r, c]
            grid = np.full(walls.shape, np.nan)
            grid[tables.free_cells[:, 0], tables.free_cells[:, 1]] = mat[:, g]
            im = ax.imshow(grid, cmap='viridis', extent=extent, interpolation='nearest')
            _draw_walls(ax, walls)
            ax.plot(*maps.ij_to_xy(tables.free_cells[g]), '*', color='r', ms=12, mec='w', mew=0.8)
            _maze_axes(ax, walls)
            ax.set_title(f'{name} (rank corr. {corr.get(name, float("nan")):.2f}), goal {c + 1}', fontsize=8)
            fig.colorbar(im, ax=ax, fraction=0.04, pad=0.02)
    fig.suptitle(title + '\nbrighter = nearer to the goal (*) by the score', fontsize=8)
    save_figure(fig, path, dpi=100)


def plot_trajectories(path: str, maze_type: str, trajectories: np.ndarray, goals: np.ndarray,
                      success: np.ndarray, lengths: np.ndarray, title: str, per_task: int = 3,
                      objects: np.ndarray | None = None) -> None:
    """Rollouts drawn on the maze: trajectories (T, E, L + 1, >= 2; xy first), goals (T, E, 2);
    objects (T, E, L + 1, 2), if given, the path of what the agent moves (AntSoccer's ball), drawn
    thin and dashed in the task's colour from a square."""
    import matplotlib.pyplot as plt

    walls = maps.maze_map(maze_type)
    rows, cols = walls.shape
    fig, axes = figure(size=(0.6 * cols + 1, 0.6 * rows + 1))
    ax = axes[0, 0]
    _draw_walls(ax, walls)
    colors = plt.cm.tab10(np.arange(trajectories.shape[0]))
    for t in range(trajectories.shape[0]):
        for e in range(min(per_task, trajectories.shape[1])):
            n = int(lengths[t, e]) + 1
            xy = trajectories[t, e, :n, :2]
            ax.plot(xy[:, 0], xy[:, 1], color=colors[t], lw=1.2, alpha=0.9, ls='-' if success[t, e] else ':')
            ax.plot(*xy[0], 'o', color=colors[t], ms=4)
            if objects is not None:
                obj = objects[t, e, :n]
                ax.plot(obj[:, 0], obj[:, 1], color=colors[t], lw=0.8, alpha=0.9, ls='--')
                ax.plot(*obj[0], 's', color=colors[t], ms=4, mec='k', mew=0.4)
            ax.plot(*goals[t, e], '*', color=colors[t], ms=11, mec='k', mew=0.5)
    _maze_axes(ax, walls)
    legend = 'solid: success, dotted: failure; o start, * goal'
    if objects is not None:
        legend += '; dashed from a square: the ball'
    ax.set_title(f'{title}\n{legend}', fontsize=8)
    save_figure(fig, path, dpi=110)


def plot_dribbles(path: str, agent_xy: np.ndarray, ball_xy: np.ndarray, goals: np.ndarray, title: str) -> None:
    """Episodes on an open floor: agent_xy, ball_xy (L + 1, E, 2) and goals (E, 2). Per episode one
    colour: the ant solid from a circle, the ball dashed from a square, its goal a star with the
    0.5 m success circle."""
    import matplotlib.pyplot as plt

    fig, axes = figure(size=(6.0, 6.0))
    ax = axes[0, 0]
    colors = plt.cm.tab10(np.arange(goals.shape[0]) % 10)
    for e in range(goals.shape[0]):
        ax.plot(agent_xy[:, e, 0], agent_xy[:, e, 1], color=colors[e], lw=1.0)
        ax.plot(*agent_xy[0, e], 'o', color=colors[e], ms=4)
        ax.plot(ball_xy[:, e, 0], ball_xy[:, e, 1], color=colors[e], lw=1.6, ls='--')
        ax.plot(*ball_xy[0, e], 's', color=colors[e], ms=5, mec='k', mew=0.4)
        ax.plot(*goals[e], '*', color=colors[e], ms=12, mec='k', mew=0.5)
        ax.add_patch(plt.Circle(goals[e], 0.5, color=colors[e], fill=False, lw=0.8))
    ax.set_aspect('equal')
    ax.grid(alpha=0.3)
    ax.set_title(f'{title}\nant solid from o, ball dashed from a square, * goal (0.5 m circle)', fontsize=8)
    save_figure(fig, path, dpi=110)


def plot_episodes(path: str, render, frames: np.ndarray, targets: np.ndarray, success: np.ndarray,
                  lengths: np.ndarray, title: str, count: int = 6) -> str | None:
    """A filmstrip per task: `count` frames evenly over each task's first episode, rendered by
    `render(qpos (F, nq), target) -> (images, why)`. frames (T, L + 1, nq); targets (T, k);
    success, lengths (T,). Returns None and prints why where `render` gives no images."""
    rows = []
    for t in range(frames.shape[0]):
        idx = np.linspace(0, int(lengths[t]), count).round().astype(int)
        images, why = render(frames[t, idx], targets[t])
        if images is None:
            print(f'episodes.png: skipped: {why}')
            return None
        rows.append((idx, images))
    fig, axes = figure(len(rows), count, size=(2.2, 1.8))
    for t, (idx, images) in enumerate(rows):
        for j in range(count):
            ax = axes[t, j]
            ax.imshow(images[j])
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f'step {idx[j]}', fontsize=7)
        axes[t, 0].set_ylabel(f'task {t + 1}\n{"success" if success[t] else "failure"}', fontsize=8)
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)


def plot_walks(path: str, xy: np.ndarray, head_z: np.ndarray, directions: np.ndarray, dt: float, title: str,
               frames: np.ndarray | None = None, frame_steps: np.ndarray | None = None,
               stand_height: float = 1.4) -> str:
    """Humanoid episodes on an open floor. xy (L + 1, E, 2): paths from a circle, one colour per
    episode, with the commanded direction (L, E, 2) drawn as an arrow wherever it is redrawn;
    head_z (L, E) against time, with the stand height. frames (F, H, W, 3) of the first episode at
    frame_steps (F,), if given, form a row underneath."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    n = 0 if frames is None else len(frames)
    cols = max(n, 2)
    fig = plt.figure(figsize=(2.1 * cols if n else 11.0, 5.0 + (2.0 if n else 0.0)))
    grid = fig.add_gridspec(2 if n else 1, cols, height_ratios=[5.0, 2.0] if n else None)
    ax_xy, ax_h = fig.add_subplot(grid[0, :cols // 2]), fig.add_subplot(grid[0, cols // 2:])
    colors = plt.cm.tab10(np.arange(xy.shape[1]) % 10)
    scale = max(float(np.ptp(xy.reshape(-1, 2), axis=0).max()), 1.0)  # arrow length: 8 % of the paths' extent
    for e in range(xy.shape[1]):
        ax_xy.plot(xy[:, e, 0], xy[:, e, 1], color=colors[e], lw=1.0)
        ax_xy.plot(*xy[0, e], 'o', color=colors[e], ms=4)
        redraws = np.flatnonzero(np.r_[True, np.any(directions[1:, e] != directions[:-1, e], axis=-1)])
        for t in redraws:
            ax_xy.arrow(*xy[t, e], *(0.08 * scale * directions[t, e]), color=colors[e], width=0.004 * scale,
                        alpha=0.7, length_includes_head=True)
        ax_h.plot(dt * np.arange(1, head_z.shape[0] + 1), head_z[:, e], color=colors[e], lw=0.8)
    ax_xy.set_aspect('equal', adjustable='datalim')
    ax_xy.grid(alpha=0.3)
    ax_xy.set_title('paths from o\narrows: the commanded direction where it is redrawn', fontsize=8)
    ax_h.axhline(stand_height, color='k', ls='--', lw=0.8)
    ax_h.set_xlabel('time (s)')
    ax_h.set_ylabel('head height (m)')
    ax_h.set_title(f'head height\ndashed: the stand height {stand_height} m', fontsize=8)
    ax_h.grid(alpha=0.3)
    for j in range(n):
        ax = fig.add_subplot(grid[1, j])
        ax.imshow(frames[j])
        ax.set_xticks([])
        ax.set_yticks([])
        if frame_steps is not None:
            ax.set_title(f'episode 1, {dt * frame_steps[j]:.1f} s', fontsize=7)
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path, dpi=110)


def plot_curve(path: str, curve: list[dict], title: str, x: str = 'env_steps',
               skip: tuple[str, ...] = ('iteration', 'seconds', 'env_steps_per_second')) -> str:
    """A training curve: one panel per logged metric against `x`, for a list of progress rows (dicts of
    numbers, as in an expert's expert.json). Rows missing a metric (logged by an older sitting) are gaps."""
    names = sorted({k for row in curve for k in row} - {x} - set(skip))
    if not curve or not names:
        raise ValueError(f'no curve to plot: {len(curve)} rows, metrics {names}')
    cols = min(4, len(names))
    rows = -(-len(names) // cols)
    fig, axes = figure(rows, cols, size=(3.2, 2.4))
    xs = np.array([row[x] for row in curve], float)
    for ax, name in zip(axes.flat, names):
        ys = np.array([row.get(name, np.nan) for row in curve], float)
        ax.plot(xs, ys, marker='.', lw=1.0)
        ax.set_title(name, fontsize=8)
        ax.set_xlabel(x.replace('_', ' '), fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(names):]:
        ax.set_axis_off()
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)


def _maze_paths(env, result, file, title: str) -> None:
    """trajectories.png: seed 0's evaluation paths in the maze (AntSoccer: the ball's too)."""
    traj = np.asarray(result.trajectories[0])
    moved = env.OBJECT_XY
    plot_trajectories(file('trajectories.png'), env.maze_type, traj, np.asarray(result.targets[0]),
                      np.asarray(result.success[0]), np.asarray(result.length[0]), title,
                      objects=None if moved is None else traj[..., moved[0]:moved[1]])


def _filmstrip(env, result, file, title: str) -> None:
    """episodes.png: a filmstrip of seed 0's first episode of each task (where frames were kept)."""
    if result.frames is None:
        return
    plot_episodes(file('episodes.png'), env.render_frames, np.asarray(result.frames[0]),
                  np.asarray(result.targets[0][:, 0]), np.asarray(result.success[0][:, 0]),
                  np.asarray(result.length[0][:, 0]), title)


# an env's `PICTURES` -> what a run draws of its evaluation episodes
EPISODE_PICTURES = {'maze paths': _maze_paths, 'filmstrip': _filmstrip}


def episode_pictures(env, result, file, title: str) -> None:
    """The pictures the env's family asks for (`env.PICTURES`) of a run's last evaluation `result`;
    `file(name)` gives each picture's path."""
    if env.PICTURES is not None:
        EPISODE_PICTURES[env.PICTURES](env, result, file, title)
