"""TensorBoard event files of a run: `tensorboard --logdir runs/` follows the curves while it trains.

A run directory's `tensorboard/` holds one TensorBoard run per seed (`seed_<i>/`) and one for the
mean over seeds (`mean/`), with the same tags in each, so TensorBoard overlays the seeds in one
chart. Tags: every metric of metrics.jsonl under its own name (`value/loss`, ...; `steps_per_s` in
`mean/` only), `eval/success` and `eval/task_<k>` at every evaluation point, `eval/final_success`
for the final policy's extra episodes, and `pretrain/<metric>` at pre-training steps counted back
from 0 (the last pre-training chunk is logged at step 0, the first at -pretrain_steps + chunk), so
that pre-training sits left of training on the same step axis.

A resumed run restarts each writer with TensorBoard's purge step, so events past the checkpoint it
resumes from are hidden, as the run redoes them. `read_scalars` reads the files back (tests, scripts).
"""

from __future__ import annotations

import glob
import os
import struct
import time

import numpy as np


class EventLog:
    """Writers for `<logdir>/mean` and `<logdir>/seed_<i>`, i < seeds. `purge_step`: drop events at
    steps >= it that an earlier sitting wrote (None: a new run)."""

    def __init__(self, logdir: str, seeds: int, purge_step: int | None = None):
        from tensorboardX import SummaryWriter

        names = ['mean'] + [f'seed_{i}' for i in range(seeds)]
        self.seeds = seeds
        # tensorboardX names a file by the second it opened it; the suffix keeps two sittings in one second apart
        # and in order
        suffix = f'.{time.time_ns():020d}'
        self.writers = {n: SummaryWriter(os.path.join(logdir, n), purge_step=purge_step, flush_secs=30,
                                         filename_suffix=suffix) for n in names}

    def scalars(self, step: int, values: dict) -> None:
        """Log each value at `step`: a scalar to `mean/`; an array with one entry per seed to each
        `seed_<i>/` and its mean to `mean/`."""
        for tag, v in values.items():
            arr = np.asarray(v, np.float64)
            if arr.ndim == 0:
                self.writers['mean'].add_scalar(tag, float(arr), step)
                continue
            if arr.shape != (self.seeds,):
                raise ValueError(f'{tag}: expected a scalar or one value per seed ({self.seeds},), got {arr.shape}')
            for i, x in enumerate(arr):
                self.writers[f'seed_{i}'].add_scalar(tag, float(x), step)
            self.writers['mean'].add_scalar(tag, float(arr.mean()), step)

    def flush(self) -> None:
        for w in self.writers.values():
            w.flush()

    def close(self) -> None:
        for w in self.writers.values():
            w.close()


def _records(path: str):
    """The payloads of a TFRecord file (8-byte length, 4-byte CRC, payload, 4-byte CRC); a record cut
    short by a kill ends the file."""
    with open(path, 'rb') as f:
        while True:
            head = f.read(12)
            if len(head) < 12:
                return
            (n,) = struct.unpack('<Q', head[:8])
            payload = f.read(n)
            if len(payload) < n or len(f.read(4)) < 4:
                return
            yield payload


def read_scalars(logdir: str) -> dict[str, list[tuple[int, float]]]:
    """tag -> [(step, value), ...] of one writer's directory (e.g. `<run>/tensorboard/mean`), in
    writing order over its event files, with each purge applied as TensorBoard applies it."""
    from tensorboardX.proto import event_pb2

    files = sorted(glob.glob(os.path.join(logdir, 'events.out.tfevents.*')))
    if not files:
        raise FileNotFoundError(f'{logdir}: no TensorBoard event files')
    out: dict[str, list[tuple[int, float]]] = {}
    for path in files:
        for payload in _records(path):
            ev = event_pb2.Event.FromString(payload)
            if ev.HasField('session_log') and ev.session_log.status == event_pb2.SessionLog.START:
                out = {t: [(s, v) for s, v in pts if s < ev.step] for t, pts in out.items()}
            for val in ev.summary.value:
                if val.HasField('simple_value'):
                    out.setdefault(val.tag, []).append((int(ev.step), float(val.simple_value)))
    return out
