"""The co-simulation master's adaptive communication step (``Experiment(adaptive=True)``):
step doubling with rollback through FMU states, for :class:`fltrack.master.cosim.CoSimulation`
(moved out of cosim.py to keep it under 600 lines).  An FMU's request to end the
simulation (errors.Terminated) ends the loop at the last accepted step: it is not a failed
trial to retry with a smaller step."""
import math

from .errors import MasterError, Terminated
from .experiment import Progress
from .interrupts import check as check_interrupt


def adaptive_loop(self, ex, inst, outs, advance, exchange, write, progress):
    """Step doubling with rollback through FMU states.  From the saved state at t, one
    step of H and two of H/2 are compared on every connected output; the local error of
    the zero-order-hold coupling is O(H^2), so the two-half-steps result is kept when
    max |y_2 - y_1| / (tol + tol |y_2|) <= 1 and the next H is scaled by
    0.9 (1/err)^(1/2) (at most 2x, at least 0.2x).  A rejected or failed trial (an FMU
    error, e.g. a diverging flip) restores the state and halves; below step_min the
    error stands.  self: the CoSimulation."""
    cp = self.coupling
    order = cp.order
    checked = []  # per component: positions of its connected outputs in its fetch list
    for n in order:
        used = {l.src_var for links in cp.links.values() for l in links if l.src == n}
        checked.append([k for k, v in enumerate(cp.fetch[n]) if v in used])
    tol = ex.tolerance
    hmax = ex.step_max if ex.step_max is not None else ex.output_interval
    oi = ex.output_interval
    t, H = ex.start, ex.step
    n_out = 1
    stats = {"accepted": 0, "rejected": 0, "failed": 0, "h_min_used": math.inf,
             "h_max_used": 0.0, "steps": []}
    self._stats = stats
    logger = self.logger
    report = Progress(progress, ex.stop)

    def snapshot():
        return [[outs[i][k] for k in checked[i]] for i in range(len(inst))]

    while t < ex.stop - 1e-12 * max(1.0, abs(ex.stop)):
        t_out = ex.start + n_out * oi
        h = min(H, t_out - t)
        states = [c.save_state() for c in inst]
        mark = logger.mark()
        try:
            try:
                advance(t, h)
                logger.check_since(mark)
                y1 = snapshot()
                for c, st in zip(inst, states):
                    c.restore_state(st)
                exchange(t)
                advance(t, 0.5 * h)
                advance(t + 0.5 * h, 0.5 * h)
                logger.check_since(mark)
                y2 = snapshot()
                err = 0.0
                for a, b in zip(y1, y2):
                    for u, v in zip(a, b):
                        e = abs(v - u) / (tol + tol * abs(v))
                        if e > err:
                            err = e
                failed = False
            except Terminated:   # ends the run at the last accepted step (not a failure)
                raise
            except MasterError:
                if h <= ex.step_min * (1 + 1e-9):
                    raise
                failed, err = True, math.inf
            if err <= 1.0 or (h <= ex.step_min * (1 + 1e-9) and not failed):
                t = t_out if abs(t + h - t_out) <= 1e-12 * max(1.0, abs(t_out)) else t + h
                stats["accepted"] += 1
                stats["h_min_used"] = min(stats["h_min_used"], h)
                stats["h_max_used"] = max(stats["h_max_used"], h)
                stats["steps"].append((t, h))
                self._steps_done += 1
                if t == t_out:
                    write(t)
                    n_out += 1
                grow = 2.0 if err == 0.0 else min(2.0, max(0.2, 0.9 / math.sqrt(err)))
                if h == H or grow < 1.0:
                    H = min(hmax, max(ex.step_min, h * grow))
            else:
                stats["failed" if failed else "rejected"] += 1
                logger.rollback(mark)
                for c, st in zip(inst, states):
                    c.restore_state(st)
                exchange(t)
                H = max(ex.step_min, h * (0.5 if failed else max(0.2, 0.9 / math.sqrt(err))))
        finally:
            for c, st in zip(inst, states):
                c.free_state(st)
        report(t)
        check_interrupt(t)
    report.done(t)
    return t, self._rows, self._last_written
