"""Videos of evaluation episodes: one file per task of its first episode, from the qpos the batched
evaluation recorded (`EvalResult.frames`), rendered by the env (`render_frames`: mazes from above
with the goal disc, the cube from OGBench's front camera with its targets).

The writer is imageio, which hgr_mjx has through its dependencies: MP4 (H.264) where imageio finds
an encoder (the `av` or `imageio-ffmpeg` package), else an animated GIF through Pillow, so no new
dependency is needed. Long episodes keep every k-th frame, so that a video has at most
`MAX_FRAMES` frames at `FPS` frames per second (`stride`). Where no OpenGL backend
starts, nothing is written and the reason is returned: a video never fails an evaluation.
"""

from __future__ import annotations

import importlib.util
import math
import os

import numpy as np

from hgr_mjx.files import atomic_output

FPS = 30
MAX_FRAMES = 300


def _mp4_plugin() -> str | None:
    """imageio's plugin that encodes H.264 here: 'pyav' (the `av` package), 'FFMPEG' (`imageio-ffmpeg`), or None."""
    if importlib.util.find_spec('av'):
        return 'pyav'
    return 'FFMPEG' if importlib.util.find_spec('imageio_ffmpeg') else None


def encoder() -> str:
    """'mp4' where imageio can encode H.264 (pyav or imageio-ffmpeg installed), else 'gif'."""
    return 'gif' if _mp4_plugin() is None else 'mp4'


def write_video(stem: str, frames: np.ndarray, fps: int = FPS) -> str:
    """Write frames (F, H, W, 3) uint8 to `stem`.mp4 (or .gif, `encoder`) atomically; returns the path."""
    import imageio.v3 as iio

    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or not len(frames):
        raise ValueError(f'frames must be (F, H, W, 3) uint8 with F > 0, got {frames.shape} {frames.dtype}')
    plugin = _mp4_plugin()
    kind = 'gif' if plugin is None else 'mp4'
    path = f'{stem}.{kind}'
    with atomic_output(path, suffix=f'.{kind}') as tmp:
        if plugin is not None:
            kw = dict(codec='libx264', fps=fps) if plugin == 'pyav' else dict(fps=fps, macro_block_size=2)
            iio.imwrite(tmp, frames, plugin=plugin, extension='.mp4', **kw)
        else:
            iio.imwrite(tmp, frames, extension='.gif', duration=1000 / fps, loop=0)
    return path


def stride(length: int, max_frames: int = MAX_FRAMES) -> int:
    """Every how many steps a video of an episode of `length` steps keeps a frame."""
    return max(1, math.ceil((length + 1) / max_frames))


def episode_videos(env, frames: np.ndarray, targets: np.ndarray, lengths: np.ndarray, task_ids, directory: str,
                   max_frames: int = MAX_FRAMES) -> tuple[list[str], str | None]:
    """One video per task of its first episode: frames (T, L + 1, nq) qpos, targets (T, k) and
    lengths (T,) of each task's first episode, task_ids (T,) the tasks the rows are. Returns (paths,
    None), or ([], why) where the env cannot render (no OpenGL backend)."""
    frames, targets, lengths = np.asarray(frames), np.asarray(targets), np.asarray(lengths)
    if not (frames.shape[0] == targets.shape[0] == lengths.shape[0] == len(task_ids)):
        raise ValueError(f'one row per task: frames {frames.shape}, targets {targets.shape}, lengths '
                         f'{lengths.shape}, task ids {list(task_ids)}')
    os.makedirs(directory, exist_ok=True)
    paths = []
    for t, task in enumerate(task_ids):
        k = stride(int(lengths[t]), max_frames)
        images, why = env.render_frames(frames[t, :int(lengths[t]) + 1:k], targets[t])
        if images is None:
            return [], why
        paths.append(write_video(os.path.join(directory, f'task_{int(task)}'), images))
    return paths, None


def seed_videos(env, result, task_ids, directory: str) -> tuple[list[str], str | None]:
    """`episode_videos` of seed 0 of a per-seed EvalResult (leading axis S) recorded with frames: its
    first episode of each task; rows follow `task_ids`."""
    return episode_videos(env, np.asarray(result.frames[0]), np.asarray(result.targets[0][:, 0]),
                          np.asarray(result.length[0][:, 0]), task_ids, directory)
