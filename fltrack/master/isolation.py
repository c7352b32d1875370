"""Isolation: an FMU in a worker process of its own, behind the instance protocol of the
co-simulation master (:mod:`fltrack.master.instances`), the pattern of libcosim's proxyfmu.

Why a process: native code of an FMU runs in the caller's address space.  An FMU that
segfaults, aborts or calls ``exit()`` ends the master with it (no message, the rows in the
write buffer lost); one that hangs hangs the master.  In a worker, a crash is an end of file
on the pipe and an exit status (``killed by signal 11 (SIGSEGV)``, ``exit code 3``), a hang a
reply that does not come within the call timeout (the worker is then killed): both become a
:class:`MasterError` naming the component, the FMI call, the time and the signal or code,
and the master stops as for any FMU error, keeping its rows.  Each worker also has its own
Python interpreter, so pythonfmu FMUs no longer share ``sys.modules`` and the binary's
interpreter state with each other or with the master (docs/architecture.md).

What exists and why it is not used: FMPy's remoting (``fmpy/remoting``) runs win32 FMUs on
win64 and win64/linux64 FMUs through wine or WSL over TCP; it has no same-platform mode, no
FMI 3 and no call timeout.  libcosim's proxy-fmu is C++ (Thrift, a conan build), FMI 1/2 Co-
Simulation only.  The worker here is the master's own instance classes (FMI 2 and 3
Co-Simulation, Model Exchange integrated by the master) run in ``python -m
fltrack.master.worker``, driven over a socket pair with the standard library's
``multiprocessing.connection`` framing (pickle).

Cost: calls that return nothing (set inputs, step, free a state) are sent without waiting;
the worker answers only calls that return something (outputs, a state) or end a phase, and
reports an error of an unanswered call with the next answer (the calls in between are
skipped, as an exception would skip them in one process).  So a co-simulation step costs one
round trip per component (docs/benchmarks.md).  The timeout applies to each wait for an
answer, which covers the calls sent since the last one.  A shared page holds the sequence
number of the call the worker is in, so a crash or a hang names that call.
"""
import mmap
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
from multiprocessing.connection import Connection
from pathlib import Path

from .errors import MasterError, Terminated

#: seconds a call may take before the FMU is declared hung (per wait for an answer)
DEFAULT_CALL_TIMEOUT = 60.0
#: seconds a worker may take to start and load its FMU (a Python start, imports, dlopen),
#: at least: the call timeout is for the FMU's calls, not for the start of an interpreter
START_TIMEOUT = 120.0

#: what each protocol method calls in the FMU, by component kind (for the messages)
_FMI_NAMES = {
    "cs2": {"load": "loading the FMU's shared library", "instantiate": "fmi2Instantiate",
            "setup": "fmi2SetupExperiment", "set_parameters": "fmi2Set* (parameters)",
            "enter_init": "fmi2EnterInitializationMode",
            "exit_init": "fmi2ExitInitializationMode", "configure": "configure",
            "set_inputs": "fmi2SetReal", "get_outputs": "fmi2GetReal", "do_step": "fmi2DoStep",
            "save_state": "fmi2GetFMUstate", "restore_state": "fmi2SetFMUstate",
            "free_state": "fmi2FreeFMUstate", "close": "fmi2Terminate / fmi2FreeInstance"},
    "cs3": {"load": "loading the FMU's shared library",
            "instantiate": "fmi3InstantiateCoSimulation", "setup": "setup",
            "set_parameters": "fmi3Set* (parameters)",
            "enter_init": "fmi3EnterInitializationMode",
            "exit_init": "fmi3ExitInitializationMode", "configure": "configure",
            "set_inputs": "fmi3SetFloat64", "get_outputs": "fmi3GetFloat64",
            "do_step": "fmi3DoStep", "save_state": "fmi3GetFMUState",
            "restore_state": "fmi3SetFMUState", "free_state": "fmi3FreeFMUState",
            "close": "fmi3Terminate / fmi3FreeInstance"},
}
_FMI_NAMES["me"] = {**_FMI_NAMES["cs2"], "do_step": "the integration over a step (Model Exchange)",
                    "instantiate": "instantiating for Model Exchange",
                    "save_state": "saving the state", "restore_state": "restoring the state"}


def signal_text(returncode: int) -> str:
    """'killed by signal 11 (SIGSEGV: Segmentation fault)' or 'exit code 3'."""
    if returncode < 0:
        try:
            sig = signal.Signals(-returncode)
            return f"killed by signal {-returncode} ({sig.name}: {signal.strsignal(sig)})"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exit code {returncode}"


def _worker_env():
    """The environment of a worker: ours, with the folder holding the fltrack package first
    on PYTHONPATH (so that ``-m fltrack.master.worker`` finds this fltrack)."""
    env = dict(os.environ)
    here = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([here] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH")
                                                  else []))
    return env


class WorkerInstance:
    """The instance protocol of :mod:`fltrack.master.instances` for an FMU run in a worker
    process: kind "cs2" (FmuInstance), "cs3" (Fmu3Instance) or "me" (MeCsInstance, with
    solver_options).  Log messages of the FMU arrive with each answer and are recorded in
    logger under the component's name, as if the FMU ran here."""

    def __init__(self, name, path, kind, info, unzipdir, logger, solver_options=None,
                 timeout: float | None = None):
        self.name, self.path, self.kind, self.info = name, path, kind, info
        self._logger = logger
        self.timeout = DEFAULT_CALL_TIMEOUT if timeout is None else float(timeout)
        self._names = _FMI_NAMES[kind]
        self._seq = 0
        self._sent = {}          # sequence number -> (method, t) of calls not yet answered
        self._n_out = None
        self._proc = None
        self._reported = False   # a crash or hang was reported (with the worker's stderr)
        self._loading = False
        ours, theirs = socket.socketpair()
        self._mark_file = tempfile.TemporaryFile()
        self._mark_file.write(b"\0" * mmap.PAGESIZE)
        self._mark_file.flush()
        self._mark = mmap.mmap(self._mark_file.fileno(), mmap.PAGESIZE)
        self._stderr = tempfile.TemporaryFile()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "fltrack.master.worker", str(theirs.fileno()),
                 str(self._mark_file.fileno()), str(os.getpid())],
                pass_fds=(theirs.fileno(), self._mark_file.fileno()),
                stdin=subprocess.DEVNULL, stderr=self._stderr, env=_worker_env())
        except OSError as exc:
            raise MasterError(f"component '{name}': cannot start its worker process: {exc}",
                              component=name) from None
        finally:
            theirs.close()
        self._conn = Connection(ours.detach())
        # answered, but awaited only by the first call (the workers start in parallel)
        self._send("load", (kind, name, str(path), info, str(unzipdir), solver_options), None,
                   True)
        self._loading = True

    # ------------------------------------------------------------------ the pipe
    def _send(self, method, args, t, answer):
        self._seq += 1
        self._sent[self._seq] = (method, t)
        try:
            self._conn.send((self._seq, method, args, answer))
        except OSError:
            self._died(method, t)

    def _post(self, method, args, t=None):
        """Send a call without waiting for its answer."""
        self._send(method, args, t, False)

    def _call(self, method, args=(), t=None, timeout=None):
        """Send a call and wait for its answer (and the errors of the calls before it)."""
        if self._loading:   # the worker's start and the FMU's loading first
            self._loading = False
            self._answer("load", None, max(self.timeout, START_TIMEOUT))
        self._send(method, args, t, True)
        return self._answer(method, t, self.timeout if timeout is None else timeout)

    def _answer(self, method, t, timeout):
        try:
            ready = self._conn.poll(timeout)
        except OSError:
            self._died(method, t)
        if not ready:
            self._hung(method, t, timeout)
        try:
            result, error, log = self._conn.recv()
        except (EOFError, OSError):
            self._died(method, t)
        self._sent.clear()
        for instance, status, text in log:
            self._logger.record(instance, status, text)
        if error is not None:
            reason, component, variable, time, terminated = error
            if terminated is not None:   # the FMU asked to end the simulation: not a failure
                raise Terminated.again(reason, component, time, terminated,
                                       self._logger.messages(self.name))
            raise MasterError(reason, component=component, variable=variable, time=time,
                              log=self._logger.messages(self.name))
        return result

    def _in_call(self, method, t):
        """(method, t) of the call the worker was in: the shared page's sequence number."""
        seq = struct.unpack_from("<Q", self._mark, 0)[0]
        return self._sent.get(seq, (method, t))

    def _where(self, method, t):
        call = self._names.get(method, method)
        return f"in {call}" + ("" if t is None else f" at t = {t:.6g} s")

    def _died(self, method, t):
        """The worker ended: wait for its status and raise the error naming it."""
        method, t = self._in_call(method, t)
        try:
            rc = self._proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:  # pragma: no cover - closed its end but lives on
            self._proc.kill()
            rc = self._proc.wait()
        how = signal_text(rc)
        self._reported = True
        what = ("the FMU crashed" if rc < 0 else
                "the FMU ended its process (an FMU must return a status, not exit)")
        raise MasterError(f"component '{self.name}' ({Path(self.path).name}): {what} "
                          f"{self._where(method, t)}: worker process {how}{self._last_words()}",
                          component=self.name, time=t, log=self._logger.messages(self.name))

    def _hung(self, method, t, timeout):
        method, t = self._in_call(method, t)
        pid = self._proc.pid
        self._kill()
        self._reported = True
        raise MasterError(f"component '{self.name}' ({Path(self.path).name}): no answer "
                          f"{self._where(method, t)} within the call timeout of {timeout:g} s: "
                          f"the FMU hangs; its worker process (pid {pid}) was killed",
                          component=self.name, time=t, log=self._logger.messages(self.name))

    def _last_words(self):
        """The tail of the worker's standard error, if it wrote any."""
        try:
            self._stderr.seek(0, os.SEEK_END)
            size = self._stderr.tell()
            self._stderr.seek(max(0, size - 2000))
            text = self._stderr.read().decode(errors="replace").strip()
        except (OSError, ValueError):
            return ""
        if not text:
            return ""
        lines = text.splitlines()[-8:]
        return "\n  worker stderr:\n" + "\n".join(f"    {line}" for line in lines)

    def _kill(self):
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()

    # ------------------------------------------------------------------ the protocol
    def instantiate(self):
        self._call("instantiate")

    def setup(self, start, stop):
        self._post("setup", (start, stop), start)

    def set_parameters(self, params):
        self._post("set_parameters", (params,))

    def configure(self, inputs, outputs):
        self._n_out = len(outputs)
        self._post("configure", (list(inputs), list(outputs)))

    def enter_init(self):
        self._call("enter_init")

    def exit_init(self):
        self._call("exit_init")

    def set_inputs(self, values, t):
        self._post("set_inputs", (list(values), t), t)

    def get_outputs(self, t):
        return self._call("get_outputs", (t,), t)

    def do_step(self, t, h):
        if self._n_out:   # the answer comes with the outputs read next
            self._post("do_step", (t, h), t)
        else:
            self._call("do_step", (t, h), t)

    def save_state(self):
        return self._call("save_state")

    def restore_state(self, state):
        self._call("restore_state", (state,))

    def free_state(self, state):
        self._post("free_state", (state,))

    def close(self):
        """Terminate and free the instance in the worker, then end the worker (killed if it
        does not answer within min(timeout, 10 s)).  What the worker wrote to its standard
        error goes to ours (unless a crash or hang report carried it already)."""
        if self._proc is None:
            return
        try:
            if self._proc.poll() is None:
                try:
                    self._call("close", timeout=min(self.timeout, 10.0))
                except MasterError:
                    pass
                try:
                    self._proc.wait(timeout=min(self.timeout, 10.0))
                except subprocess.TimeoutExpired:
                    self._kill()
        finally:
            self._kill()
            self._proc = None
            self._conn.close()
            self._mark.close()
            self._mark_file.close()
            try:
                self._stderr.seek(0)
                text = self._stderr.read().decode(errors="replace")
                if text and not self._reported:
                    sys.stderr.write(text)
            except (OSError, ValueError):
                pass
            self._stderr.close()
