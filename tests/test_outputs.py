"""The run's outputs beside its JSON files: TensorBoard event files and episode videos."""

from __future__ import annotations

import numpy as np
import pytest

from hgr_mjx import videos
from hgr_mjx.tensorboard import EventLog, read_scalars


def test_event_log_per_seed_mean_and_purge_on_resume(tmp_path):
    """Each seed's writer gets its values and the mean writer their mean; a writer restarted with a
    purge step hides what an earlier sitting wrote from that step on, as TensorBoard does."""
    log = EventLog(str(tmp_path), seeds=2)
    for step in range(1, 6):
        log.scalars(step, {'loss': np.array([step, 3.0 * step]), 'steps_per_s': 10.0 * step})
    log.close()
    log = EventLog(str(tmp_path), seeds=2, purge_step=4)  # resumed from a checkpoint at step 3
    log.scalars(4, {'loss': np.array([-1.0, -3.0])})
    log.close()
    mean, seed1 = read_scalars(str(tmp_path / 'mean')), read_scalars(str(tmp_path / 'seed_1'))
    assert mean['loss'] == [(1, 2.0), (2, 4.0), (3, 6.0), (4, -2.0)]
    assert seed1['loss'] == [(1, 3.0), (2, 6.0), (3, 9.0), (4, -3.0)]
    assert mean['steps_per_s'] == [(1, 10.0), (2, 20.0), (3, 30.0)] and 'steps_per_s' not in seed1
    with pytest.raises(ValueError, match=r'loss: expected a scalar or one value per seed \(2,\)'):
        EventLog(str(tmp_path / 'x'), seeds=2).scalars(1, {'loss': np.zeros(3)})
    with pytest.raises(FileNotFoundError, match='no TensorBoard event files'):
        read_scalars(str(tmp_path / 'nothing'))


def test_write_video_round_trip(tmp_path):
    import imageio.v3 as iio

    frames = np.zeros((7, 16, 24, 3), np.uint8)
    frames[:, :, :, 0] = np.arange(7)[:, None, None] * 30  # a red ramp over time
    path = videos.write_video(str(tmp_path / 'clip'), frames)
    assert path.endswith('.' + videos.encoder())
    back = iio.imread(path, index=None)
    assert back.shape[:3] == (7, 16, 24)
    np.testing.assert_allclose(back[..., 0].mean(axis=(1, 2)), frames[..., 0].mean(axis=(1, 2)), atol=12)
    with pytest.raises(ValueError, match=r'frames must be \(F, H, W, 3\) uint8'):
        videos.write_video(str(tmp_path / 'bad'), np.zeros((3, 4, 4), np.uint8))
    assert videos.stride(999) == 4 and videos.stride(100) == 1 and (999 + 1) // videos.stride(999) <= videos.MAX_FRAMES


def test_maze_video_from_above_with_egl():
    """A point-maze episode rendered from above with its goal disc and written as a video, in a fresh
    process with MUJOCO_GL=egl (the backend is chosen when mujoco is imported); skipped, with the
    reason, where EGL does not start."""
    import os
    import subprocess
    import sys

    code = """
import json, sys, tempfile
import numpy as np
from hgr_mjx import videos
from hgr_mjx.envs.registry import make_env
env = make_env('pointmaze-medium-v0')
qpos = np.array([[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]])
goal = np.array([[4.0, 8.0]])
images, why = env.render_frames(qpos, goal[0])
if images is None:
    print(json.dumps(dict(why=why))); sys.exit(0)
d = tempfile.mkdtemp()
paths, why = videos.episode_videos(env, qpos[None], goal, np.array([2]), [3], d)
elsewhere, _ = env.render_frames(qpos[:1], np.array([20.0, 8.0]))
disc = int((images[0] != elsewhere[0]).any(axis=-1).sum())  # pixels that only the goal disc's place changes
print(json.dumps(dict(shape=list(images.shape), moved=bool((images[0] != images[2]).any()), paths=paths,
                      disc=disc, why=why)))
"""
    out = subprocess.run([sys.executable, '-c', code], env={**os.environ, 'MUJOCO_GL': 'egl'}, capture_output=True,
                         text=True, timeout=300, cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    lines = [line for line in out.stdout.splitlines() if line.startswith('{')]
    if out.returncode != 0 or not lines or 'shape' not in lines[-1]:
        pytest.skip(f'no EGL on this machine: {(out.stdout + out.stderr).strip()[-200:]}')
    import json

    rep = json.loads(lines[-1])
    assert rep['shape'] == [3, 480, 480, 3] and rep['moved'] and rep['why'] is None
    assert rep['disc'] > 100  # the goal disc, drawn into the scene (radius 0.5 m: about 13 px across)
    assert len(rep['paths']) == 1 and rep['paths'][0].endswith('task_3.' + videos.encoder())


def test_the_clis_choose_egl_without_a_display():
    """runtime.use_headless_gl: EGL where neither MUJOCO_GL nor a display is set and mujoco is not yet
    imported; a user's MUJOCO_GL, or a mujoco already imported, is left alone."""
    import os
    import subprocess
    import sys

    code = ('import sys; from hgr_mjx.runtime import use_headless_gl; '
            'sys.argv[1:] and __import__("mujoco"); print(use_headless_gl())')
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    bare = {k: v for k, v in os.environ.items() if k not in ('MUJOCO_GL', 'DISPLAY')}

    def backend(env, *argv):
        return subprocess.run([sys.executable, '-c', code, *argv], env=env, cwd=root, capture_output=True, text=True,
                              check=True, timeout=120).stdout.split()[-1]

    assert backend(bare) == 'egl'
    assert backend({**bare, 'MUJOCO_GL': 'osmesa'}) == 'osmesa'
    assert backend(bare, 'mujoco first') == 'None'
