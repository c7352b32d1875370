"""Plots and headline figures of a planar vehicle's run (2-vector positions)."""
import numpy as np

from fltrack.studies.plots import plot_run
from fltrack.studies.metrics import summary
from fltrack.studies.results import Results, commands


def _planar_csv(path, n=201):
    """A planar run: the vehicle's 2-vector o_world on a circle 0.1 m off the target,
    the exosystem's 3-vectors (a non-zero third element, which a planar comparison must
    not read), the quadrotor's command groups."""
    t = np.linspace(0.0, 20.0, n)
    cols = {"time": t}
    cols["plant.o_world[1]"], cols["plant.o_world[2]"] = 10 * np.cos(t) + 0.1, 10 * np.sin(t)
    for g in ("target_pos", "ref_pos"):
        cols[f"exosystem.{g}[1]"], cols[f"exosystem.{g}[2]"] = 10 * np.cos(t), 10 * np.sin(t)
        cols[f"exosystem.{g}[3]"] = np.full(n, 5.0)
    cols["controller.thrust"] = 1.0 + 0.5 * np.sin(t)
    for i in (1, 2, 3):
        cols[f"controller.torque_body[{i}]"] = i * np.cos(t)
    with open(path, "w") as fh:
        fh.write(",".join(cols) + "\n")
        for k in range(n):
            fh.write(",".join(repr(float(v[k])) for v in cols.values()) + "\n")
    return path


def test_planar_positions_are_2_vectors_and_compare_with_the_first_two(tmp_path):
    r = Results(_planar_csv(tmp_path / "results.csv"))
    assert r.vector("plant.o_world").shape == (201, 2)
    assert r.vector("exosystem.target_pos").shape == (201, 3)
    s = summary(r)
    assert abs(s["max_norm_y"] - 0.1) < 1e-9 and abs(s["final_norm_y"] - 0.1) < 1e-9
    assert abs(s["peak_thrust"] - 1.5) < 1e-3 and abs(s["peak_torque"] - 3.0) < 1e-9


def test_a_planar_run_gets_a_planar_path_plot(tmp_path):
    paths = plot_run(_planar_csv(tmp_path / "results.csv"), tmp_path / "out", "planar")
    assert [p.name for p in paths] == ["path2d.png", "errors.png", "inputs.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_the_commands_are_the_vehicle_tables(tmp_path):
    v, comp, force, torque = commands(Results(_planar_csv(tmp_path / "results.csv")))
    assert (v.name, comp, force) == ("quadrotor", "controller", ["controller.thrust"])
    assert torque == [f"controller.torque_body[{i}]" for i in (1, 2, 3)]


def test_a_vehicle_with_vector_forces(tmp_path, monkeypatch):
    """A fully actuated vehicle's force is a vector group: peak_force and its norm, one
    line per element (the table entry here borrows two 3-vector outputs of the quadrotor's
    controller as its force and torque groups)."""
    from fltrack.ssp import vehicles
    fake = vehicles.Vehicle("fake", plant="plant", controller="controller", dimension=3,
                            measurements=(), commands=("yI", "y"), target=(), force="yI",
                            torque="y")
    monkeypatch.setattr(vehicles, "_VEHICLES", {"fake": fake})
    path = _planar_csv(tmp_path / "results.csv")
    text = path.read_text().splitlines()
    head = text[0] + "," + ",".join(f"controller.{g}[{i}]" for g in ("yI", "y") for i in (1, 2, 3))
    rows = [line + "," + ",".join(str(float(k % 7) * s) for s in (1, -2, 3, 0.5, 0.5, 0.5))
            for k, line in enumerate(text[1:])]
    path.write_text("\n".join([head] + rows) + "\n")
    r = Results(path)
    v, comp, force, torque = commands(r)
    assert v is fake and force == [f"controller.yI[{i}]" for i in (1, 2, 3)]
    s = summary(r)
    assert "peak_thrust" not in s and s["peak_force"] == 18.0
    assert abs(s["peak_force_norm"] - 6.0 * 14 ** 0.5) < 1e-9 and s["peak_torque"] == 3.0
    assert [p.name for p in plot_run(path, tmp_path / "out")][-1] == "inputs.png"
