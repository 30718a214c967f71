"""Orbax checkpoints of a run's full state (agent params and targets, optimiser, RNG, step).

Orbax writes each step to a temporary directory and renames it when complete, so a kill leaves
the last finished checkpoint intact. The resolved config and the evaluation history are JSON
files beside it, written atomically too (`hgr_mjx.files.write_json`).
"""

from __future__ import annotations

import os

import orbax.checkpoint as ocp


def manager(run_dir: str, max_to_keep: int = 2) -> ocp.CheckpointManager:
    return ocp.CheckpointManager(os.path.abspath(os.path.join(run_dir, 'checkpoints')),
                                 options=ocp.CheckpointManagerOptions(max_to_keep=max_to_keep, create=True))


def save(mgr: ocp.CheckpointManager, step: int, state) -> None:
    mgr.save(step, args=ocp.args.StandardSave(state))
    mgr.wait_until_finished()


def restore(mgr: ocp.CheckpointManager, like) -> tuple[int | None, object]:
    """(step, state) of the latest checkpoint, shaped like `like`; (None, like) if there is none."""
    step = mgr.latest_step()
    if step is None:
        return None, like
    try:
        return step, mgr.restore(step, args=ocp.args.StandardRestore(like))
    except ValueError as e:  # orbax: tree structures or shapes differ
        raise ValueError(f"checkpoint {step} in {mgr.directory} does not match this run's state: another agent, "
                         f"config or seed count, or an older hgr_mjx whose optimiser state had another layout. "
                         f"Resume with the run's own settings, or start a new run directory. ({e})") from e
