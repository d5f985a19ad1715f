"""Building a program (program.py) with constant folding (Cycles' ShaderGraph::constant_fold).

    b = Builder()
    uv = b.attr(A_UV, 3)                       # a Value: registers that vary per hit
    k = b.const((0.5, 0.5, 0.5))               # a Value whose numbers are known
    c = b.op(OP_MIX, 3, a=b.const(0.5), b=k, c=uv, p=BLEND["MIX"])
    prog = b.finish({O_BASE: c, ...}, defaults) # a Program

A Value is a register index, its width and, when every input of the operation that made it is
known, its numbers (`Value.const`). An operation whose inputs are all known (and that reads
neither the hit nor an image) is evaluated here, by the interpreter itself (eval.execute on the
one instruction), and becomes a constant: it emits no instruction. A material whose outputs are
all known therefore compiles to constants only (`Program.varying` False).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import program as P
from .eval import execute


@dataclass(frozen=True)
class Value:
    """Registers [reg, reg + width) of a program; const: their numbers when known at compile time."""
    reg: int
    width: int
    const: tuple = None

    @property
    def known(self) -> bool:
        return self.const is not None


class Builder:
    def __init__(self):
        self.code: list = []
        self.init: list = []
        self.curves: list = []
        self._consts: dict = {}
        self.bank = 0          # attr() reads this bump bank (program.ATTR_BANK)

    def _alloc(self, width: int, values=None) -> int:
        reg = len(self.init)
        self.init.extend(values if values is not None else [0.0] * width)
        return reg

    def const(self, values) -> Value:
        """A known value (a number or a tuple of numbers); equal constants share registers."""
        vals = tuple(float(v) for v in np.atleast_1d(np.asarray(values, np.float64)).ravel())
        key = tuple(np.float64(v).tobytes() for v in vals)  # NaN-safe, −0 distinct
        if key not in self._consts:
            self._consts[key] = Value(self._alloc(len(vals), list(vals)), len(vals), vals)
        return self._consts[key]

    def part(self, v: Value, i: int, width: int = 1) -> Value:
        """Components [i, i + width) of v."""
        if v.known:
            return self.const(v.const[i:i + width])
        return Value(v.reg + i, width)

    def join(self, parts) -> Value:
        """One vector of the scalars `parts` (Values of width 1, or numbers)."""
        parts = [p if isinstance(p, Value) else self.const(p) for p in parts]
        if all(p.known for p in parts):
            return self.const(sum((p.const for p in parts), ()))
        regs = [p.reg for p in parts]
        if all(r == regs[0] + i for i, r in enumerate(regs)):
            return Value(regs[0], len(parts))
        out = self._alloc(len(parts))
        for i, p in enumerate(parts):
            self.code.append((P.OP_COPY, out + i, p.reg, 1, 0, 0))
        return Value(out, len(parts))

    def attr(self, offset: int, width: int) -> Value:
        """The hit attribute attrs[offset : offset + width] (never known)."""
        out = self._alloc(width)
        self.code.append((P.OP_ATTR, out, offset + self.bank * P.ATTR_BANK, width, 0, 0))
        return Value(out, width)

    def op(self, op: int, width: int, a=None, b=None, c=None, p: int = 0, ints=()) -> Value:
        """Emit (or fold) one instruction writing `width` registers. a, b, c: Values (their
        registers are the operands) or ints (for operands that are numbers, see program.py);
        ints: which of 'a', 'b', 'c' are plain ints."""
        args = {"a": a, "b": b, "c": c}
        regs = []
        known = op in P.FOLDABLE
        for name in ("a", "b", "c"):
            v = args[name]
            if v is None:
                regs.append(0)
            elif name in ints or isinstance(v, (int, np.integer)):
                regs.append(int(v))
            else:
                regs.append(v.reg)
                known = known and v.known
        if known:
            return self.const(self._fold(op, width, regs, p))
        out = self._alloc(width)
        self.code.append((op, out, regs[0], regs[1], regs[2], p))
        return Value(out, width)

    def _fold(self, op, width, regs, p):
        r = np.array(self.init + [0.0] * width, np.float64)
        out = len(self.init)
        code = np.array([[op, out, regs[0], regs[1], regs[2], p]], np.int32)
        curves = np.concatenate(self.curves) if self.curves else np.zeros((P.CURVE_N, 4))
        empty_u8, empty_f16, empty_f32 = np.zeros(4, np.uint8), np.zeros(4, np.uint16), np.zeros(4, np.float32)
        execute(code, 0, 1, r, np.zeros(P.ATTR_N), np.zeros((1, 4), np.int64), empty_u8, empty_f16, empty_f32,
                curves)
        return tuple(r[out:out + width])

    def curve_table(self, table) -> int:
        """Add a sampled (CURVE_N, 4) table; its index for OP_CURVE's p."""
        t = np.asarray(table, np.float64).reshape(P.CURVE_N, 4)
        self.curves.append(t)
        return len(self.curves) - 1

    def finish(self, outputs: dict, defaults) -> P.Program:
        """A Program whose output slot O_* is outputs[O_*] (a Value of the slot's width) or, for
        slots not given, defaults[O_*] (defaults (O_N,) numbers)."""
        d = np.asarray(defaults, np.float64).reshape(P.O_N)
        outs = np.zeros(P.O_N, np.int32)
        varying = False
        slot = 0
        while slot < P.O_N:
            w = P.OUTPUT_WIDTH.get(slot, 1)
            v = outputs.get(slot)
            if v is None:
                v = self.const(d[slot:slot + w])
            if v.width != w:
                raise ValueError(f"output {slot} needs width {w}, got {v.width}")
            varying = varying or not v.known
            outs[slot:slot + w] = np.arange(v.reg, v.reg + w)
            slot += w
        code = np.array(self.code, np.int32).reshape(-1, 6)
        if not varying:
            # Only constants: drop every instruction (nothing runs at a hit).
            code = np.zeros((0, 6), np.int32)
        return P.Program(code, np.array(self.init, np.float64), outs, varying, list(self.curves))
