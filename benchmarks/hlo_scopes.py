"""Which part of a training step each compiled kernel belongs to, read from the optimised HLO.

The agents name their passes with `jax.named_scope` (HIQL: goal_codes, value_online, value_target,
value_advantage, low_actor, high_actor; every agent: sample_batch, optimizer, target_update). XLA
keeps the name stack in each instruction's `op_name` metadata, with `transpose(...)` around the
ops of a backward pass. `instruction_scopes` maps every instruction of a compiled program's text
to (scope, direction); `benchmarks/step_profile.py` joins that with the profiler's kernels (each
kernel event names its instruction in its `hlo_op` stat) to sum device time by pass (`scope_key`).
"""

from __future__ import annotations

import collections
import re

SCOPES = ('sample_batch', 'goal_codes', 'value_online', 'value_target', 'value_advantage', 'low_actor',
          'high_actor', 'optimizer', 'target_update')
UNNAMED = 'unnamed'  # an instruction whose name stack holds none of SCOPES (loss arithmetic, metrics, the loop)

_HEADER = re.compile(r'^(?:ENTRY\s+)?%?([\w.\-]+)\s.*\{\s*$')  # computations start unindented
_INSTRUCTION = re.compile(r'^\s*(?:ROOT\s+)?%?([\w.\-]+)\s*=\s*(.*)$')
_OP_NAME = re.compile(r'op_name="([^"]*)"')
_CALLS = re.compile(r'calls=%?([\w.\-]+)')
_SCOPE = re.compile(rf'(?:^|[/(])({"|".join(SCOPES)})(?=[/)]|$)')


def normalize(name: str) -> str:
    """Instruction names as kernels spell them: '.' and '-' become '_' (loop_fusion.7 -> loop_fusion_7)."""
    return re.sub(r'[.\-]', '_', name)


def scope_of(op_name: str) -> tuple[str, str]:
    """(innermost scope of SCOPES in the name stack, 'backward' under a transpose else 'forward')."""
    found = _SCOPE.findall(op_name)
    scope = found[-1] if found else UNNAMED
    return scope, 'backward' if 'transpose(' in op_name else 'forward'


def instruction_op_names(hlo_text: str) -> dict[str, str]:
    """Normalised instruction name -> op_name, for every instruction of an HLO module's text.

    An instruction without metadata (XLA often strips it from fusions) takes the most common op_name
    of the computation it calls, so a fusion is named after the ops fused into it; one with neither
    (a loop-carried copy, say) gets ''.
    """
    own, calls, body, seen = {}, {}, collections.defaultdict(list), set()
    computation = None
    for line in hlo_text.splitlines():
        header = _HEADER.match(line)
        if header:
            computation = header.group(1)
            continue
        inst = _INSTRUCTION.match(line)
        if not inst:
            continue
        name, rest = inst.groups()
        seen.add(name)
        op = _OP_NAME.search(rest)
        if op:
            own[name] = op.group(1)
            if computation is not None:
                body[computation].append(op.group(1))
        called = _CALLS.search(rest)
        if called:
            calls[name] = called.group(1)
    names = {}
    for name in seen:
        op_name = own.get(name)
        if op_name is None and body.get(calls.get(name)):
            op_name = collections.Counter(body[calls[name]]).most_common(1)[0][0]
        names[normalize(name)] = op_name or ''
    return names


def instruction_scopes(hlo_text: str) -> dict[str, tuple[str, str]]:
    """Normalised instruction name -> (scope, direction) for every instruction of the module."""
    return {name: scope_of(op_name) for name, op_name in instruction_op_names(hlo_text).items()}


def scope_key(instruction: str, scopes: dict[str, tuple[str, str]]) -> str:
    """'scope/direction' of a kernel's instruction in `instruction_scopes`' map, or 'unmatched'
    for one the module does not name."""
    hit = scopes.get(normalize(instruction))
    return 'unmatched' if hit is None else f'{hit[0]}/{hit[1]}'
