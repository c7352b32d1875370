"""The sweep client's loop (fltrack.studies.sweep.engine._loop) when a task of several runs
fails as a whole (Dask's KilledWorker: one run crashed its worker): which run did it cannot
be told, so each of its runs goes again in a task of its own; only the run that fails alone
is an error row, the others are rows of their own.  A stand-in for the Dask client runs the
tasks at once, in order."""
import types

import distributed

from fltrack.studies.sweep import engine


class _Future:
    def __init__(self, rows=None, exc=None):
        self.status = "error" if exc else "finished"
        self._rows, self._exc = rows, exc

    def result(self):
        return self._rows

    def exception(self):
        return self._exc


class _Client:
    """submit() runs the task now: a task holding the crashing run fails as a whole."""
    status = "running"

    def __init__(self, crash):
        self.crash, self.tasks = crash, []

    def submit(self, fn, ctx, runs, pure=False, key=None):
        self.tasks.append([r.index for r in runs])
        if any(r.index == self.crash for r in runs):
            return _Future(exc=RuntimeError("KilledWorker: the worker died running this task"))
        return _Future(rows=[{"run": r.index, "key": r.key, "status": "bounded", "wall_s": 1e-3}
                             for r in runs])


class _Table:
    path = "runs.csv"

    def __init__(self):
        self.rows, self.written = [], 0

    def add(self, row):
        self.rows.append(row)
        self.written += 1


def test_a_failed_chunk_is_run_again_one_run_a_task(monkeypatch):
    monkeypatch.setattr(distributed, "wait", lambda futs, timeout, return_when:
                        (set(futs[:1]), set(futs[1:])))
    monkeypatch.setattr(engine, "context", lambda sweep: {})
    runs = [types.SimpleNamespace(index=i, key=f"k{i}", values={}) for i in range(200)]
    client, table = _Client(crash=137), _Table()
    progress = types.SimpleNamespace(update=lambda failed: None)
    engine._loop(client, None, runs, table, progress, window=8)
    by_run = {r["run"]: r for r in table.rows}
    assert sorted(by_run) == list(range(200)) and len(table.rows) == 200
    assert [i for i, r in by_run.items() if r["status"] == "error"] == [137]
    assert "KilledWorker" in by_run[137]["reason"]
    chunked = [t for t in client.tasks if 137 in t]
    assert len(chunked) == 2 and len(chunked[0]) > 1 and chunked[1] == [137]
    # the failed chunk's other runs went again one per task, and nothing ran twice otherwise
    again = {i for t in client.tasks if len(t) == 1 for i in t} & set(chunked[0])
    assert again == set(chunked[0])
