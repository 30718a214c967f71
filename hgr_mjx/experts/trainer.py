"""What every expert shares: its command line, its training sittings, and its files.

An expert is trained by one of the learners in `ALGORITHMS` (`ppo`, `sac`), each a module with a
`Config`, `init`, `iteration`, `steps_per_iteration`, `resumable`, `resume`, `policy_of`, `policy_like`
and `act`. An expert directory holds the policy (orbax, `policy/`), `expert.json` (the learner's name
and config, the training curve, the wall time, the measured quality, the command and revision),
`curve.png` (that curve drawn, one panel per metric) and, with
`--keep-train-state`, `train_state/` (the networks, the optimiser state, the step count, and SAC's replay; the learner's
`resumable`) so that `--resume DIR` continues training in a later sitting. `main` runs one sitting: it
trains until `--env-steps`, `--max-minutes` (training time) or `--wall-minutes` (set-up and compile too),
saves, measures the deterministic policy with the expert's own `measure` (unless
`--no-measure`), and records the quality in `expert.json`. Every
`--checkpoint-minutes` of training, and once more before the measurement, it saves into `--out`
as well (`quality` null until measured), so a sitting killed on the way resumes from there with
`--resume OUT`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from typing import Callable

import jax

from hgr_mjx import plots
from hgr_mjx.experts.learners import ppo, sac
from hgr_mjx.files import write_json

ALGORITHMS = {ppo.NAME: ppo, sac.NAME: sac}


def algorithm(x):
    """The learner module of a config or train state (one of `ALGORITHMS`)."""
    for module in ALGORITHMS.values():
        if isinstance(x, (module.Config, module.TrainState)):
            return module
    raise TypeError(f'not the config or train state of a learner in {sorted(ALGORITHMS)}: {type(x).__name__}')


def save(out_dir: str, policy: dict, meta: dict, train_state: dict | None = None) -> None:
    """The policy (a learner's `policy_checkpoint`, orbax) and `expert.json` into out_dir; with train_state
    (its `resumable`), also what `--resume` needs under train_state/."""
    import orbax.checkpoint as ocp

    os.makedirs(out_dir, exist_ok=True)
    root = os.path.abspath(out_dir)
    ckpt = ocp.StandardCheckpointer()
    ckpt.save(os.path.join(root, 'policy'), policy, force=True)
    if train_state is not None:
        ckpt.save(os.path.join(root, 'train_state'), train_state, force=True)
    ckpt.wait_until_finished()
    write_json(os.path.join(out_dir, 'expert.json'), meta)


def restore_train_state(path: str, fresh, prog: str):
    """`fresh` (a learner's new train state: environments and key) with what its `resumable` saved in path."""
    import orbax.checkpoint as ocp

    where = os.path.join(os.path.abspath(path), 'train_state')
    if not os.path.isdir(where):
        raise FileNotFoundError(f'no train state to resume at {where} (saved by `{prog} --keep-train-state`; '
                                f'the package ships the policy only)')
    learner = algorithm(fresh)
    return learner.resume(fresh, ocp.StandardCheckpointer().restore(where, learner.resumable(fresh)))


def load_config(path: str, prog: str, what: str = 'an') -> tuple:
    """(learner config, expert.json) of a saved expert (one without 'algorithm' is PPO's, which came
    first); FileNotFoundError naming the expert (`what`, e.g. 'ant') and the command that trains one."""
    meta_path = os.path.join(path, 'expert.json')
    if not os.path.exists(meta_path):
        raise FileNotFoundError(f'no {what} expert at {path}: train one with `{prog}`')
    with open(meta_path) as f:
        meta = json.load(f)
    name = meta.get('algorithm', ppo.NAME)
    if name not in ALGORITHMS:
        raise ValueError(f'{meta_path}: unknown algorithm {name!r}; one of {sorted(ALGORITHMS)}')
    config = ALGORITHMS[name].Config
    return config(**{k: tuple(v) if isinstance(v, list) else v for k, v in meta['config'].items()}), meta


def overrides(items: list[str], current: dict) -> dict:
    """The `--override FIELD=VALUE` items whose FIELD is in `current` (name -> its value now), each VALUE
    read as the type of the value it replaces (a number, true/false, or text); ValueError naming the item."""
    out = {}
    for item in items:
        name, eq, text = item.partition('=')
        if name not in current:
            continue
        old = current[name]
        if not eq:
            raise ValueError(f'--override {item}: expected {name}=VALUE')
        if isinstance(old, bool):
            if text.lower() not in ('true', 'false'):
                raise ValueError(f'--override {item}: expected {name}=VALUE with true or false')
            out[name] = text.lower() == 'true'
        elif isinstance(old, (int, float)):
            try:
                out[name] = type(old)(text)
            except ValueError:
                kind = 'an integer' if isinstance(old, int) else 'a number'
                raise ValueError(f'--override {item}: {name} takes {kind}') from None
        elif isinstance(old, str):
            out[name] = text
        else:
            raise ValueError(f'--override {item}: {name} (now {old!r}) cannot be overridden')
    return out


def _check_overrides(items: list[str], known: set[str]) -> None:
    for item in items:
        if item.partition('=')[0] not in known:
            raise ValueError(f'--override {item}: unknown setting; one of {", ".join(sorted(known))}')


def env_settings(args: argparse.Namespace, prog: str, settings: dict) -> dict:
    """The settings to build a sitting's env from: on `--resume`, those its expert.json recorded under 'env'
    (as its PPO config replaces the PPO flags), those it lacks from `settings`, changed by any `--override`
    (with `--measure-only`, those of the expert in `--out`); else `settings`, from the flags."""
    source = args.out if args.measure_only else args.resume
    if not source:
        return settings
    # a setting newer than the saved expert takes its flag's value (its default: the aid off)
    saved = {**settings, **load_config(source, prog)[1].get('env', {})}
    return {**saved, **overrides(args.override, saved)}


def load_policy(path: str, obs_size: int, action_size: int, prog: str,
                what: str = 'an') -> Callable[[jax.Array], jax.Array]:
    """act(expert input) -> action in [-1, 1] (its learner's deterministic action) of a saved expert."""
    import orbax.checkpoint as ocp

    cfg, _ = load_config(path, prog, what)
    learner = algorithm(cfg)
    like = learner.policy_like(cfg, obs_size, action_size)
    saved = ocp.StandardCheckpointer().restore(os.path.join(os.path.abspath(path), 'policy'), like)
    return lambda x: learner.act(saved, x, cfg, action_size)


def measure_saved(path: str, prog: str, env, measure: Callable, picture: Callable | None, num_envs: int,
                  seed: int, command: str) -> dict:
    """Measure the deterministic policy of the expert saved at path (`measure` on env, `picture` into
    path/rollouts.png, with the seed's keys) and record the quality in its expert.json, with
    `quality_measured` saying by which command, revision and device. The end of a sitting and
    `--measure-only` both measure this way."""
    from hgr_mjx.records import git_revision
    from hgr_mjx.runtime import versions

    cfg, meta = load_config(path, prog)
    act = load_policy(path, env.observation_size, env.action_size, prog)
    meta['quality'] = measure(env, act, jax.random.PRNGKey(seed + 1), num_envs=num_envs, steps=cfg.episode_length)
    meta['quality_measured'] = dict(command=command, git_revision=git_revision(), versions=versions())
    write_json(os.path.join(path, 'expert.json'), meta)
    if picture is not None:
        picture(env, act, jax.random.PRNGKey(seed + 2), os.path.join(path, 'rollouts.png'))
    print(json.dumps(meta['quality']))
    return meta


def build_parser(prog: str, description: str, package_dir: str, defaults, env_steps: int) -> argparse.ArgumentParser:
    """The expert command line: the learner's config fields and the sitting's flags. `defaults` is a
    learner config (this expert's defaults) or a dict of them by learner name, the first the default, with
    `--algorithm` to choose; a config flag then takes the chosen learner's default (`config_from_args`)."""
    algos = defaults if isinstance(defaults, dict) else {algorithm(defaults).NAME: defaults}
    p = argparse.ArgumentParser(prog=prog, description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.expert_defaults = algos  # read by config_from_args and main
    p.add_argument('--env-steps', type=int, default=env_steps, help='environment steps to train for (default %(default)s)')
    if len(algos) > 1:
        p.add_argument('--algorithm', choices=list(algos), default=None,
                       help=f'the learner (default {next(iter(algos))}; with --resume, the saved expert\'s)')
    fields: dict[str, dict] = {}  # field -> {learner name: its default}
    helps: dict[str, dict] = {}  # field -> {learner name: its help}
    for name, cfg in algos.items():
        for f in dataclasses.fields(cfg):
            fields.setdefault(f.name, {})[name] = getattr(cfg, f.name)
            helps.setdefault(f.name, {})[name] = f.metadata.get('help', f.name)
    for field, by_algo in fields.items():
        flag, example = f'--{field.replace("_", "-")}', next(iter(by_algo.values()))
        shown = {a: ' '.join(map(str, v)) if isinstance(v, tuple) else v for a, v in by_algo.items()}
        where = ', '.join(f'{a}: {v}' for a, v in shown.items()) if len(algos) > 1 else f'{next(iter(shown.values()))}'
        who = '' if len(by_algo) == len(algos) else f'{"/".join(by_algo).upper()} only: '
        texts = helps[field]
        text = next(iter(texts.values())) if len(set(texts.values())) == 1 else '; '.join(
            f'{a}: {t}' for a, t in texts.items())
        help_ = f'{who}{text} (default {where})'.replace('%', '%%')
        if isinstance(example, bool):
            p.add_argument(flag, action=argparse.BooleanOptionalAction, default=None, help=help_)
        elif isinstance(example, (int, float, str)):
            p.add_argument(flag, type=type(example), default=None, help=help_)
        elif isinstance(example, tuple):
            p.add_argument(flag, type=int, nargs='+', default=None, metavar='N', help=help_)
    p.add_argument('--max-minutes', type=float, default=None,
                   help='end training after this much training time (set-up and compile excluded), then save '
                        'and measure')
    p.add_argument('--wall-minutes', type=float, default=None,
                   help='end training once this much wall time has passed since the sitting began (set-up and '
                        'compile included; the save and the measurement come after), for a sitting in a fixed slot')
    p.add_argument('--resume', default=None,
                   help='a saved expert directory to continue training from; its learner and config replace the flags')
    p.add_argument('--override', action='append', default=[], metavar='FIELD=VALUE',
                   help='with --resume: change one saved setting from this sitting on (repeatable): a config field '
                        '(e.g. entropy_coef=0.001; not the networks\' sizes) or an env setting '
                        "recorded in expert.json['env'] (e.g. standing_starts=0.8); expert.json records the result")
    p.add_argument('--checkpoint-minutes', type=float, default=10.0,
                   help='minutes of training between saves into --out (with the train state if '
                        '--keep-train-state), so a killed sitting can --resume from there; 0 = every iteration '
                        '(default %(default)s)')
    p.add_argument('--log-every', type=int, default=20, help='iterations between progress lines')
    p.add_argument('--measure-envs', type=int, default=128, help='episodes of the final quality measurement')
    p.add_argument('--measure', action=argparse.BooleanOptionalAction, default=True,
                   help='measure the policy (and draw its rollouts) at the end of the sitting; --no-measure saves '
                        'its compile and run time in the sittings before the last (default %(default)s)')
    p.add_argument('--measure-only', action='store_true',
                   help="train nothing: measure the expert saved in --out (and draw its rollouts) on this "
                        "machine, and write the quality into its expert.json with where it was measured")
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--out', default=package_dir, help='where the expert is saved (default: inside the package)')
    p.add_argument('--keep-train-state', action='store_true',
                   help='also save the train state (both networks, the optimiser) under OUT/train_state, for --resume')
    return p


def algorithm_name(args: argparse.Namespace, parser: argparse.ArgumentParser) -> str:
    """The learner of this sitting: the saved expert's with --resume (or --measure-only, of --out), else
    --algorithm, else the expert's first; ValueError where --algorithm contradicts the saved expert."""
    chosen = getattr(args, 'algorithm', None)
    source = args.out if args.measure_only else args.resume
    if source:
        saved = algorithm(load_config(source, parser.prog)[0]).NAME
        if chosen not in (None, saved):
            raise ValueError(f'--algorithm {chosen}: the expert at {source} was trained with {saved}')
        return saved
    return chosen or next(iter(parser.expert_defaults))


def config_from_args(args: argparse.Namespace, parser: argparse.ArgumentParser, name: str):
    """The config of learner `name` for a fresh sitting: its expert defaults, changed by the config flags
    given; ValueError naming a flag given that is another learner's."""
    default = parser.expert_defaults[name]
    own = {f.name for f in dataclasses.fields(default)}
    given = {f.name: getattr(args, f.name) for cfg in parser.expert_defaults.values()
             for f in dataclasses.fields(cfg) if getattr(args, f.name, None) is not None}
    foreign = sorted(set(given) - own)
    if foreign:
        raise ValueError(f'--{foreign[0].replace("_", "-")} is not a setting of {name}')
    return dataclasses.replace(default, **{k: tuple(v) if isinstance(v, list) else v for k, v in given.items()})


def main(parser: argparse.ArgumentParser, env, measure: Callable, argv: list[str] | None = None,
         picture: Callable | None = None, measure_env=None, env_settings: dict | None = None) -> int:
    """One training sitting on `env` of the learner `algorithm_name` picks; `measure(env, act, key, num_envs,
    steps)` -> quality dict;
    `picture(env, act, key, path)`, if given, draws rollouts of the policy into OUT/rollouts.png. Both run
    on `measure_env` if given (an env without training aids), else on `env`. `env_settings` (what `env` was
    built with) is recorded in expert.json as 'env', where `env_settings()` finds it on --resume."""
    from hgr_mjx.records import git_revision
    from hgr_mjx.runtime import enable_compilation_cache, versions

    args = parser.parse_args(argv)
    enable_compilation_cache()
    command = ' '.join([parser.prog] + (argv if argv is not None else sys.argv[1:]))
    if args.override and (not args.resume or args.measure_only):
        raise ValueError('--override changes the saved settings of a --resume; a fresh sitting takes the flags')
    if args.measure_only:
        measure_saved(args.out, parser.prog, measure_env or env, measure, picture, args.measure_envs, args.seed,
                      command)
        return 0
    t_init = time.time()
    key, curve = jax.random.PRNGKey(args.seed), []
    name = algorithm_name(args, parser)
    learner = ALGORITHMS[name]
    if args.resume:
        cfg, prior = load_config(args.resume, parser.prog)
        fields = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)
                  if f.name not in learner.FIXED_ON_RESUME}
        _check_overrides(args.override, set(fields) | set(env_settings or {}))
        cfg = dataclasses.replace(cfg, **overrides(args.override, fields))
        curve = list(prior.get('curve', []))
        key = jax.random.fold_in(key, int(prior.get('env_steps', 0)))  # new envs and noise, not a replay
        state = restore_train_state(args.resume, learner.init(key, env, cfg), parser.prog)
    else:
        cfg = config_from_args(args, parser, name)
        state = learner.init(key, env, cfg)
    jax.block_until_ready(state)
    t0 = time.time()
    init_seconds = t0 - t_init
    print(f'{cfg.num_envs} envs set up in {init_seconds:.0f} s; compiling the {name.upper()} iteration', flush=True)
    step = jax.jit(lambda s: learner.iteration(s, env, cfg), donate_argnums=0).lower(state).compile()
    compile_seconds = time.time() - t0
    iters = max(1, args.env_steps // learner.steps_per_iteration(cfg))
    steps_before, start = int(state.env_steps), time.time()
    budget = float('inf') if args.max_minutes is None else 60.0 * args.max_minutes
    wall_budget = float('inf') if args.wall_minutes is None else 60.0 * args.wall_minutes

    def record(state, seconds: float, quality: dict | None) -> dict:
        run_steps = int(state.env_steps) - steps_before
        return dict(algorithm=name, config=dataclasses.asdict(cfg), curve=curve, train_seconds=round(seconds, 1),
                    init_seconds=round(init_seconds, 1), compile_seconds=round(compile_seconds, 1),
                    env_steps_this_run=run_steps,
                    env_steps_per_second=round(run_steps / max(seconds, 1e-9)), quality=quality,
                    env_steps=int(state.env_steps), resumed_from_env_steps=steps_before if args.resume else None,
                    git_revision=git_revision(), versions=versions(), command=command,
                    **({} if env_settings is None else dict(env=env_settings)))

    def checkpoint(state, seconds: float) -> dict:
        meta = record(state, seconds, None)
        save(args.out, learner.policy_of(state), meta,
             train_state=learner.resumable(state) if args.keep_train_state else None)
        if curve:
            plots.plot_curve(os.path.join(args.out, 'curve.png'), curve,
                             f'{parser.prog}: {int(state.env_steps):,} env steps, {cfg.num_envs} envs')
        return meta

    saved_at, saving = 0.0, 0.0  # training seconds at the last save; seconds spent saving (not training)
    for i in range(iters):
        state, m = step(state)
        env_steps = int(state.env_steps)  # waits for the iteration
        seconds = time.time() - start - saving
        out_of_time = seconds >= budget or time.time() - t_init >= wall_budget
        if (i + 1) % args.log_every == 0 or i + 1 == iters or out_of_time:
            row = dict(iteration=i + 1, env_steps=env_steps, seconds=round(seconds, 1),
                       env_steps_per_second=round((env_steps - steps_before) / seconds),
                       **{k: round(float(v), 4) for k, v in m.items()})
            curve.append(row)
            print(row, flush=True)
        if out_of_time:
            which = f'{args.max_minutes} min' if seconds >= budget else f'{args.wall_minutes} min wall-time'
            print(f'stopping at the {which} budget after {i + 1} of {iters} iterations', flush=True)
            break
        if seconds - saved_at >= 60.0 * args.checkpoint_minutes and i + 1 < iters:
            t_save = time.time()
            checkpoint(state, seconds)
            saved_at, saving = seconds, saving + time.time() - t_save
    seconds = time.time() - start - saving
    meta = checkpoint(state, seconds)  # before measuring: a kill from here on loses no training
    if args.measure:
        measure_saved(args.out, parser.prog, measure_env or env, measure, picture, args.measure_envs, args.seed,
                      command)
    print(f'saved the expert{"" if args.measure else " (not measured)"} to {args.out} after {seconds / 60:.1f} min '
          f'of training ({meta["env_steps_per_second"]:,} env steps/s; set-up {init_seconds:.0f} s, compile '
          f'{compile_seconds:.0f} s)')
    return 0
