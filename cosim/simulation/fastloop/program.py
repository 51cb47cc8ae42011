"""The compiled loop's program: one base step of an algorithm as a list of FMI calls and
arithmetic, worked out once before the run instead of decided again at every step.

The Python loop (Execution.exchange, then the algorithm's ``step``) is the specification: it
reads and writes link by link.  The compiler follows it symbolically.  A value is a *symbol*,
the slot of the values array that holds it and how many times that slot had been written
then, so two symbols are equal only when they are the same computation on the same inputs,
which gives the same bits.  What that makes known before the run:

- a get from an output nothing has changed since (no step of its slave, no set of an input it
  depends on, by the model description's dependencies) returns the value already read: no call;
- a value written to an input that already holds it (the same symbol) sets nothing;
- writes to one slave wait until something could see them (a get of an output that depends on
  them, an output derivative, its step, a sample) and then go in one set call, and gets from one
  slave since it last changed share one call.

So every call the program makes is one the Python loop makes too, with the same values, in an
order that keeps every output read after the inputs it depends on are set.  A value the
destination would refuse (outside its declared range, a rate not finite) is set at once where
the Python loop writes it, so a run stops at the same point in both.  Left out, as nothing
could see them: a rate the exchange reads that Gauss-Seidel replaces before any call sees it
(with its get, so it is not checked either), and the rates still waiting after the last exchange.

Which calls are needed depends only on what happened before, so the programs of the first steps
differ and then repeat: with step multiples, with the period of their least common multiple.
Compiling stops when the state after a step is that of one period earlier."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

# op kinds: master_loop.c has the same numbers
GET, GET_RATES, SET, SET_RATES, STEP, SCALE, TIMES, SLOPE, END_VALUE, SET_IF_MOVING, COPY, CHECK, SAMPLE = range(13)
CALLS = (GET, GET_RATES, SET, SET_RATES)
ZERO = (0, 0)  # slot 0 holds 0.0 and is never written: the rate of a link nothing extrapolates
FINITE = 1.7976931348623157e308  # the largest double: a rate's range, so an infinite one is refused
MAX_PERIOD = 64  # steps in a period of the step multiples the compiled loop takes


@dataclass
class Op:
    kind: int
    slave: int = -1
    vrs: list = field(default_factory=list)
    slots: list = field(default_factory=list)
    out: int = 0
    ins: tuple = ()
    x: float = 0.0
    y: float = 0.0
    check: tuple | None = None  # (slave, vr, lo, hi): where a refused value is set at once
    read: tuple | None = None   # (step, link) of the exchange's rate read this op scales


@dataclass
class Program:
    """One base step: ``ops`` up to the SAMPLE op is the exchange at t, after it the steps;
    ``final`` sets the values still waiting at the sample, when this is the last exchange."""

    ops: list
    final: list


@dataclass
class Compiled:
    prologue: list  # programs of steps 0, 1, ... before the period
    period: list    # then these, over and over
    n_slots: int


class _Compiler:
    def __init__(self, links, slaves, plan, probed, input_ranges, unseen=frozenset()):
        self.links, self.slaves, self.plan = links, slaves, plan
        # (step, link) of the exchange's rate reads left out: in an earlier compilation nothing
        # read them before the algorithm replaced them; their symbol is that of a slot never written
        self.unseen, self.n = unseen, 0
        self.index = {s.name: i for i, s in enumerate(slaves)}
        self.probed = probed  # slave indices with recorded variables
        self.ranges = input_ranges  # per link: (lo, hi) of its destination input
        self.slot_of: dict = {}
        self.gen = [0]  # per slot: times written
        # what the inputs hold, what waits to be set, what was read and is still valid
        self.held: dict = {}
        self.held_rate: dict = {}
        self.waiting = {i: {} for i in range(len(slaves))}        # slave -> vr -> (symbol, input name)
        self.waiting_rates = {i: {} for i in range(len(slaves))}
        self.cache = {i: {} for i in range(len(slaves))}   # slave -> vr -> (raw value, output name)
        self.rcache = {i: {} for i in range(len(slaves))}  # slave -> vr -> (raw output derivative, name)
        # symbol -> where it was stored (last, rate, held, held_rate, waiting, cse), for renaming;
        # a place may hold another symbol since: it is looked at again before use
        self.refs: dict = {}
        self.cse: dict = {}
        self.last = [ZERO] * len(links)
        self.rate = [ZERO] * len(links)
        self.ops: list = []
        self.calls: dict = {}  # (kind, slave) -> indices in ops of its get calls
        # per slave: where (in ops) it last changed, for gets to share a call
        self.stepped_at: dict = {}
        self.values_changed_at: dict = {}  # a step or a set of values
        self.set_at: dict = {}       # (slave, input name) -> op index
        self.rate_set_at: dict = {}
        self.depends = {i: s.may_depend for i, s in enumerate(slaves)}
        self.all_inputs = {i: s.inputs for i, s in enumerate(slaves)}

    # ---------------------------------------------------------------- symbols

    def _fresh(self, sym):
        return sym == ZERO or self.gen[sym[0]] == sym[1]

    def _slot(self, site):
        if site not in self.slot_of:
            self.slot_of[site] = len(self.gen)
            self.gen.append(0)
        return self.slot_of[site]

    def _overwrite(self, slot):
        """A new symbol in ``slot``.  A link's last value or rate still in it moves to a slot of
        the link's own first (every use of the symbol follows it); what waits to be set with
        anything else in it is set first."""
        current = (slot, self.gen[slot])
        # a waiting value is set before its slot is written again, so only current symbols wait
        holders = [place for place in self.refs.get(current, ()) if self._at(place) == current]
        keeper = next((place for place in holders if place[0] in ("last", "rate")), None)
        if keeper is not None:
            kept = self._slot(keeper)
            self._rename(current, self._overwrite(kept))
            self._emit(Op(COPY, out=kept, ins=(slot,)))
        else:
            for place in holders:
                if place[0] == "waiting":
                    self._flush(place[2], rates=bool(place[1]))
        self.gen[slot] += 1
        return (slot, self.gen[slot])

    def _at(self, place):
        """The symbol now in ``place`` (see refs)."""
        kind = place[0]
        if kind == "last":
            return self.last[place[1]]
        if kind == "rate":
            return self.rate[place[1]]
        if kind in ("held", "held_rate"):
            return getattr(self, kind).get(place[1])
        if kind == "cse":
            hit = self.cse.get(place[1])
            return hit[0] if hit else None
        entry = (self.waiting_rates if place[1] else self.waiting)[place[2]].get(place[3])
        return entry[0] if entry else None

    def _ref(self, sym, place):
        if sym != ZERO:
            self.refs.setdefault(sym, []).append(place)

    def _rename(self, old, new):
        for place in self.refs.pop(old, ()):
            if self._at(place) != old:
                continue
            kind = place[0]
            if kind in ("last", "rate", "held", "held_rate"):
                getattr(self, kind)[place[1]] = new
            elif kind == "cse":
                self.cse[place[1]] = (new, self.cse[place[1]][1])
            else:
                waits = (self.waiting_rates if place[1] else self.waiting)[place[2]]
                waits[place[3]] = (new, waits[place[3]][1])
            self._ref(new, place)

    def _emit(self, op):
        self.ops.append(op)
        return len(self.ops) - 1

    def _arith(self, kind, site, ins, x=0.0, y=0.0, check=None, read=None):
        """The symbol of an arithmetic op on ``ins``: the one computed before if still in its slot
        (checked now if it was not and this value is written to an input)."""
        key = (kind, site[1:], ins, x, y)
        hit = self.cse.get(key)
        if hit is not None and self._fresh(hit[0]) and all(self._fresh(s) for s in ins):
            if check is not None and not hit[1]:
                self._emit(Op(CHECK, ins=(hit[0][0],), check=check))
                self.cse[key] = (hit[0], True)
                self._ref(hit[0], ("cse", key))
            return hit[0]
        slot = self._slot(site)
        sym = self._overwrite(slot)
        self._emit(Op(kind, out=slot, ins=tuple(s[0] for s in ins), x=x, y=y, check=check, read=read))
        self.cse[key] = (sym, check is not None)
        self._ref(sym, ("cse", key))
        return sym

    # ---------------------------------------------------------------- FMI calls

    def _flush(self, d, rates=False):
        waits = (self.waiting_rates if rates else self.waiting)[d]
        if not waits:
            return
        entries = list(waits.items())
        waits.clear()
        at = self._emit(Op(SET_RATES if rates else SET, d, [vr for vr, _ in entries],
                           [sym[0] for _, (sym, _) in entries]))
        held = self.held_rate if rates else self.held
        for vr, (sym, _) in entries:
            held[d, vr] = sym
            self._ref(sym, ("held_rate" if rates else "held", (d, vr)))
        self._changed(d, at, {name for _, (_, name) in entries}, step=False, rates=rates)

    def _changed(self, d, at, inputs, step, rates=False):
        """Slave d changed at op ``at``: a step, or a set of the values (rates) of ``inputs``."""
        if step or not rates:
            self.values_changed_at[d] = at
        if step:
            self.stepped_at[d] = at
        for name in inputs:
            (self.rate_set_at if rates else self.set_at)[d, name] = at
        cache = self.rcache[d]
        for vr in [vr for vr, (_, out) in cache.items() if step or not rates or self._depends(d, out) & inputs]:
            del cache[vr]
        if rates:
            return
        cache = self.cache[d]
        for vr in [vr for vr, (_, out) in cache.items() if step or self._depends(d, out) & inputs]:
            del cache[vr]

    def _depends(self, s, name):
        """The inputs of slave s that its variable ``name`` may depend on: all of them for a
        variable that is not an output with declared dependencies."""
        return self.depends[s].get(name, self.all_inputs[s])

    def _get(self, s, vr, name):
        deps = self._depends(s, name)
        if any(n in deps for _, n in self.waiting[s].values()):
            self._flush(s)
        since = max([self.stepped_at.get(s, -1)] + [self.set_at.get((s, n), -1) for n in deps])
        return self._fetch(GET, self.cache, s, vr, name, since)

    def _get_rate(self, s, vr, name):
        """An output derivative: it depends on every input value (through the state derivatives)
        and on the rates of the inputs the output depends on."""
        deps = self._depends(s, name)
        if self.waiting[s]:
            self._flush(s)
        if any(n in deps for _, n in self.waiting_rates[s].values()):
            self._flush(s, rates=True)
        since = max([self.values_changed_at.get(s, -1)] + [self.rate_set_at.get((s, n), -1) for n in deps])
        return self._fetch(GET_RATES, self.rcache, s, vr, name, since)

    def _fetch(self, kind, cache, s, vr, name, since):
        """What a get of kind returns: the value read before if nothing changed it since, else
        a new one, read in the first call of that kind on s after op ``since``."""
        hit = cache[s].get(vr)
        if hit is not None and self._fresh(hit[0]):
            return hit[0]
        sym = self._overwrite(self._slot((kind, s, vr)))
        self._join(kind, s, vr, sym[0], since)
        cache[s][vr] = (sym, name)
        return sym

    def _join(self, kind, s, vr, slot, since):
        """The get of vr into slot joins the first get call of its kind on s after ``since``."""
        calls = self.calls.setdefault((kind, s), [])
        i = bisect.bisect_right(calls, since)
        if i < len(calls):
            op = self.ops[calls[i]]
            op.vrs.append(vr)
            op.slots.append(slot)
            return
        calls.append(self._emit(Op(kind, s, [vr], [slot])))

    # ---------------------------------------------------------------- what the Python loop does

    def _read(self, k, site, written=True):
        """``link.read()``; ``written``: the Python loop writes the value to the link's input."""
        link = self.links[k]
        raw = self._get(self.index[link.src.name], link.src_vr, link.src_name)
        lo, hi = self.ranges[k] if written else (-math.inf, math.inf)
        return self._arith(SCALE, (site, k), (raw,), link.factor, link.offset,
                           check=(self.index[link.dst.name], link.dst_vr, lo, hi) if written else None)

    def _source_rate(self, k):
        link = self.links[k]
        if not link.src.output_derivatives:
            return ZERO
        if (self.n, k) in self.unseen:
            return (self._slot(("unseen",)), 0)
        raw = self._get_rate(self.index[link.src.name], link.src_vr, link.src_name)
        return self._arith(TIMES, ("times", k), (raw,), link.factor,
                           check=(self.index[link.dst.name], link.dst_vr, -FINITE, FINITE), read=(self.n, k))

    def _write(self, k, sym, rates=False):
        link = self.links[k]
        d, vr = self.index[link.dst.name], link.dst_vr
        waits = (self.waiting_rates if rates else self.waiting)[d]
        held = (self.held_rate if rates else self.held).get((d, vr))
        waits.pop(vr, None)
        if held != sym:
            waits[vr] = (sym, link.dst_name)
            self._ref(sym, ("waiting", int(rates), d, vr))

    def _write_rate(self, k, sym):
        if self.links[k].dst.can_interpolate:
            self._write(k, sym, rates=True)
            self.rate[k] = sym
            self._ref(sym, ("rate", k))

    def exchange(self):
        order = range(len(self.links))
        if self.plan.simultaneous:
            self.last, self.rate = [ZERO] * len(self.links), [ZERO] * len(self.links)
            values = [self._read(k, "exchange") for k in order]
            for k in order:
                self.last[k], self.rate[k] = values[k], ZERO
                self._ref(values[k], ("last", k))
                self._write(k, values[k])
        else:
            for k in order:
                self.last[k] = self.rate[k] = ZERO  # the values of the last exchange are not needed again
                self.last[k] = self._read(k, "exchange")
                self._ref(self.last[k], ("last", k))
                self._write(k, self.last[k])
        if self.plan.extrapolate:
            for k in order:
                if self.links[k].dst.can_interpolate:
                    self._write_rate(k, self._source_rate(k))

    def sample(self):
        for d in self.probed:
            self._flush(d)
        self._emit(Op(SAMPLE))

    def final(self):
        """The values still waiting, set after the last exchange, so the FMUs end with the inputs
        of the Python loop.  Rates are left out: nothing steps after the last exchange, and a rate
        the next step would have replaced (Gauss-Seidel interpolating) then needs no get at all."""
        kept = ("ops", "held", "held_rate", "waiting", "waiting_rates", "cache", "rcache", "stepped_at",
                "values_changed_at", "set_at", "rate_set_at")
        saved = {name: getattr(self, name) for name in kept}
        for name in kept[1:]:
            value = saved[name]
            setattr(self, name, {k: dict(v) if isinstance(v, dict) else v for k, v in value.items()})
        self.ops = []
        for d in range(len(self.slaves)):
            self._flush(d)
        final = self.ops
        for name in kept:
            setattr(self, name, saved[name])
        return final

    def _do_step(self, s, h):
        self._flush(s)
        self._flush(s, rates=True)
        at = self._emit(Op(STEP, s, x=h))
        self._changed(s, at, set(), step=True)

    def step(self, n):
        plan, base = self.plan, self.plan.h
        if plan.order is None:
            for i, slave in enumerate(self.slaves):
                if n % slave.step_multiple == 0:
                    self._do_step(i, slave.step_multiple * base)
            return
        k_of = {id(l): k for k, l in enumerate(self.links)}
        advanced = set()
        for name in plan.order:
            s = self.index[name]
            slave = self.slaves[s]
            if n % slave.step_multiple != 0:
                continue
            h = slave.step_multiple * base
            for link in plan.refresh.get(name, []):
                k = k_of[id(link)]
                if link.dst is slave and plan.extrapolate and slave.can_interpolate:
                    if link.src.name in advanced:
                        value = self._read(k, ("refresh", s), written=False)
                        self._write(k, self.last[k])
                        self._write_rate(k, self._arith(SLOPE, (("slope", s), k), (value, self.last[k]), h,
                                                        check=(s, link.dst_vr, -FINITE, FINITE)))
                elif link.dst is slave or link.dst.name not in advanced:
                    self._write(k, self._read(k, ("refresh", s)))
            self._do_step(s, h)
            advanced.add(name)
            if plan.extrapolate:
                for link in plan.into.get(name, []):
                    self._end_value(k_of[id(link)], h)

    def _end_value(self, k, h):
        """``if link.rate != 0.0: link.write(link.last + link.rate * h)``: the input keeps what it
        was given when the rate is zero, so the value is chosen in the loop."""
        rate = self.rate[k]
        if rate == ZERO:
            return
        link = self.links[k]
        d, vr = self.index[link.dst.name], link.dst_vr
        before = self.waiting[d].get(vr, (self.held.get((d, vr)), None))[0]
        lo, hi = self.ranges[k]
        check = (d, vr, lo, hi)
        if before is not None and self._fresh(before) and self._fresh(self.last[k]) and self._fresh(rate):
            self._write(k, self._arith(END_VALUE, (("end", d), k), (self.last[k], rate, before), h, check=check))
            return
        # what the input holds is not in a slot any more: set it in the loop when the rate is not zero
        self._flush(d)
        at = self._emit(Op(SET_IF_MOVING, d, [vr], [], ins=(self.last[k][0], rate[0]), x=h, check=check))
        self.held.pop((d, vr), None)
        self._changed(d, at, {link.dst_name}, step=False)

    # ---------------------------------------------------------------- the state between steps

    def state(self):
        """What decides the next step's program, with symbols by slot and age."""
        def canon(sym):
            return sym if sym == ZERO else (sym[0], self.gen[sym[0]] - sym[1])

        return (sorted((k, canon(v)) for k, v in self.held.items() if v is not None and self._fresh(v)),
                sorted((k, canon(v)) for k, v in self.held_rate.items() if v is not None and self._fresh(v)),
                sorted((d, vr, canon(sym)) for d, w in self.waiting.items() for vr, (sym, _) in w.items()),
                sorted((d, vr, canon(sym)) for d, w in self.waiting_rates.items() for vr, (sym, _) in w.items()),
                sorted((d, vr, canon(v[0])) for d, c in self.cache.items() for vr, v in c.items() if self._fresh(v[0])),
                sorted((d, vr, canon(v[0])) for d, c in self.rcache.items() for vr, v in c.items()
                       if self._fresh(v[0])),
                [canon(s) for s in self.last], [canon(s) for s in self.rate],
                sorted(((k[0], k[1], tuple(canon(i) for i in k[2]), k[3], k[4]), canon(v[0]), v[1])
                       for k, v in self.cse.items() if self._fresh(v[0]) and all(self._fresh(i) for i in k[2])))


def compile_plan(links, slaves, plan, probed, input_ranges) -> Compiled | None:
    """The programs of ``plan`` on ``links`` between ``slaves``, or None when the step multiples
    repeat only after more than MAX_PERIOD steps (the Python loop runs those).

    A rate the exchange reads that Gauss-Seidel replaces before anything sees it is left out
    with its get; its get may still have set the rates waiting for its slave, so the program is
    compiled once more without those reads."""
    period = 1
    for s in slaves:
        period = period * s.step_multiple // math.gcd(period, s.step_multiple)
    if period > MAX_PERIOD:
        return None
    compiled, unread = _compile(links, slaves, plan, probed, input_ranges, period, frozenset())
    if unread:
        again, _ = _compile(links, slaves, plan, probed, input_ranges, period, frozenset(unread))
        # None: a read left out was needed after all (its get had set what a later one saw)
        compiled = again or compiled
    return compiled


def _compile(links, slaves, plan, probed, input_ranges, period, unseen):
    """The programs with the exchange's rate reads ``unseen`` left out, and the reads whose values
    nothing uses; (None, None) if one left out is used."""
    c = _Compiler(links, slaves, plan, probed, input_ranges, unseen)
    programs, states = [], []
    for n in range(4 * period + 8):
        c.n = n
        c.ops, c.calls, c.stepped_at, c.values_changed_at, c.set_at, c.rate_set_at = [], {}, {}, {}, {}, {}
        c.exchange()
        c.sample()
        final = c.final()
        c.step(n % period)
        c.cse = {key: v for key, v in c.cse.items() if c._fresh(v[0])}  # what is overwritten is no help
        programs.append(Program(c.ops, final))
        states.append(c.state())
        if n >= period and states[n] == states[n - period]:
            compiled = Compiled(programs[:n - period + 1], programs[n - period + 1:], len(c.gen))
            reads = {o.read for p in programs for o in p.ops if o.read is not None}
            _prune(compiled)
            kept = [o for p in (*compiled.prologue, *compiled.period) for o in (*p.ops, *p.final)]
            never = c.slot_of.get(("unseen",))
            if never is not None and any(never in _uses(o) for o in kept):
                return None, None
            return compiled, reads - {o.read for o in kept if o.read is not None}
    raise AssertionError("the compiled loop's programs did not settle into a period")  # pragma: no cover


def _uses(op):
    if op.kind in (SET, SET_RATES):
        return set(op.slots)
    return set(op.ins)


def _defines(op):
    if op.kind in (GET, GET_RATES):
        return set(op.slots)
    return {op.out} if op.kind in (SCALE, TIMES, SLOPE, END_VALUE, COPY) else set()


def _live_before(ops, live, prune=False):
    """The slots read before being written again in ``ops`` followed by ``live``; with
    ``prune``, ops and get entries whose values nothing reads are taken out (in place)."""
    live = set(live)
    kept = []
    for op in reversed(ops):
        if op.kind in (GET, GET_RATES):
            pairs = [(vr, slot) for vr, slot in zip(op.vrs, op.slots) if slot in live]
            if prune:
                op.vrs, op.slots = [vr for vr, _ in pairs], [slot for _, slot in pairs]
            live -= set(op.slots)
            if prune and not op.vrs:
                continue
        elif op.kind in (TIMES, SLOPE, COPY) and op.out not in live:
            # a rate replaced before anything could see it (Gauss-Seidel sets it again from the
            # stepped source): not computed, so not checked either, as it is never set
            continue
        else:
            live -= _defines(op)
            live |= _uses(op)
        kept.append(op)
    if prune:
        ops[:] = kept[::-1]
    return live


def _prune(compiled: Compiled):
    """Leave out what computes values no call and no later op reads, over the prologue and the
    period repeated: live slots by a backward pass to a fixed point, then the pruning."""
    programs = [*compiled.prologue, *compiled.period]
    first = len(compiled.prologue)
    live_in = [set() for _ in programs]

    def pass_over(i, prune):
        after = live_in[i + 1] if i + 1 < len(programs) else live_in[first]
        at = next(j for j, o in enumerate(programs[i].ops) if o.kind == SAMPLE)
        exchange, steps = programs[i].ops[:at], programs[i].ops[at:]
        after_exchange = _live_before(steps, after, prune) | _live_before(programs[i].final, set(), prune)
        live = _live_before(exchange, after_exchange, prune)
        if prune:
            programs[i].ops = exchange + steps
        return live

    changed = True
    while changed:
        changed = False
        for i in reversed(range(len(programs))):
            live = pass_over(i, prune=False)
            changed |= live != live_in[i]
            live_in[i] = live
    for i in range(len(programs)):
        pass_over(i, prune=True)
