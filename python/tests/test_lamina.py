"""The Python package against the `lamina` command and itself (PYTHON.md)."""

import csv
import os
import pickle
import signal
import subprocess
import threading
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import lamina


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def test_run_equals_the_cli_sensors_to_the_bit(root, cli, tmp_path):
    # B1 8 x 8 over 0.05 s: the command writes sensors.csv with 17 significant
    # digits (round-trip); the package's arrays come from memory.
    out = tmp_path / "cli"
    subprocess.run(
        [cli, "run", str(root / "examples" / "b1.toml"), "--elements", "8,8", "--t-end", "0.05", "--out", str(out)],
        check=True,
        capture_output=True,
    )
    header, table = read_csv(out / "sensors.csv")
    res = lamina.run(str(root / "examples" / "b1.toml"), t_end=0.05, elements=(8, 8))
    assert res.status == "ok"
    assert header[:4] == ["t", "corner.x", "corner.y", "corner.z"]
    assert res.sensors["corner"].shape == (table.shape[0], 4)
    assert np.array_equal(res.sensors["corner"], table[:, 0:4])
    assert np.array_equal(res.sensors["edge_mid"][:, 1:], table[:, 4:7])
    _, energy = read_csv(out / "energy.csv")
    assert np.array_equal(res.energy["total"], energy[:, 4])
    assert res.summary["steps"] > 0 and res.summary["status"] == "ok"


def test_out_none_writes_nothing(b1_small, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = lamina.run(b1_small)
    assert res.status == "ok"
    assert list(tmp_path.iterdir()) == [], "out=None writes nothing to disk"
    res2 = lamina.run(b1_small, out=tmp_path / "b1")
    assert (tmp_path / "b1" / "summary.json").exists()
    assert np.array_equal(res.sensors["corner"], res2.sensors["corner"])


def test_advance_to_in_pieces_equals_one_run(b1_small):
    whole = lamina.run(b1_small)
    sim = lamina.Simulation(b1_small)
    for t in (0.01, 0.03, 0.05):
        sim.advance_to(t)
        assert sim.t == t
    res = sim.result()
    assert res.status == "ok"
    for name in whole.sensors:
        assert np.array_equal(res.sensors[name], whole.sensors[name])
    assert np.array_equal(res.energy["total"], whole.energy["total"])
    assert sim.steps == whole.summary["steps"]
    # The state: coordinates, nodes and a material point agree.
    corner = sim.position([0.3, 0.3])
    assert np.array_equal(corner, whole.sensors["corner"][-1, 1:])
    nodes = sim.nodes()
    assert nodes.shape == (81, 3) and np.array_equal(nodes[-1], sim.coordinates[-12:-9])
    assert sim.velocities.shape == sim.coordinates.shape == (81 * 12,)
    e = sim.energies()
    assert e["total"] == pytest.approx(whole.energy["total"][-1], abs=0)


def test_a_target_between_steps_is_reached_exactly(b1_small):
    sim = lamina.Simulation(b1_small)
    sim.advance_to(0.0123)
    assert sim.t == 0.0123
    assert sim.result().status == "paused"
    sim.advance_to(0.05)
    z = sim.result().sensors["corner"][-1, 3]
    z0 = lamina.run(b1_small).sensors["corner"][-1, 3]
    assert abs(z - z0) < 1e-6, (z, z0)
    with pytest.raises(ValueError, match="t_end"):
        sim.advance_to(0.06)


def test_set_point_force_gives_what_the_same_file_gives(b1_small, root):
    text = (root / "examples" / "b1.toml").read_text()
    text = text.replace(
        "[analysis]",
        '[[load]]\nkind = "point"\npoint = [0.3, 0.3]\nforce = [0.0, 0.0, -0.05]\n\n[analysis]',
    )
    from_file = lamina.Scenario.from_toml(text, file=str(root / "examples" / "b1_point.toml"))
    for key, value in [("plate.elements", [8, 8]), ("analysis.t_end", 0.05), ("output.vtk", False)]:
        from_file[key] = value
    reference = lamina.run(from_file)
    sim = lamina.Simulation(b1_small)
    sim.set_point_force([0.3, 0.3], [0.0, 0.0, -0.05])
    sim.advance_to(0.05)
    assert np.array_equal(sim.result().sensors["corner"], reference.sensors["corner"])
    # Replacing it between advances changes what follows, not what was.
    plain = lamina.Simulation(b1_small)
    plain.set_point_force([0.3, 0.3], [0.0, 0.0, -0.05])
    plain.advance_to(0.02)
    plain.set_point_force([0.3, 0.3], [0.0, 0.0, 0.0])
    plain.advance_to(0.05)
    r = plain.result().sensors["corner"]
    k = int(np.searchsorted(r[:, 0], 0.02))
    assert np.array_equal(r[: k + 1], reference.sensors["corner"][: k + 1])
    assert r[-1, 3] > reference.sensors["corner"][-1, 3], "without the downward force the corner is higher"
    # The energy balance goes on across the change (the jump of the load's
    # potential counts as its work).
    # Left out, the jump F dz at the change would show as a drift.
    s = plain.result().summary["energy"]
    jump = 0.05 * abs(r[k, 3] - r[0, 3])
    assert s["max_abs_drift"] < 0.5 * jump, (s, jump)
    with pytest.raises(ValueError, match="not on the"):
        sim.set_point_force([0.5, 0.1], [0, 0, 1])


def test_scenario_errors_name_the_key(root, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((root / "examples" / "b1.toml").read_text().replace("poisson_ratio = 0.3", "poisson_ratio = 0.7"))
    with pytest.raises(lamina.ScenarioError) as e:
        lamina.Scenario.load(str(bad))
    assert str(e.value).startswith(f"{bad}:15: material.poisson_ratio:"), str(e.value)
    sc = lamina.Scenario.load(str(root / "examples" / "b1.toml"))
    d = sc.to_dict()
    d["material"]["youngs_modulus"] = -1.0
    with pytest.raises(lamina.ScenarioError) as e:
        lamina.Scenario.from_dict(d)
    assert str(e.value).startswith("material.youngs_modulus: must be a positive number"), str(e.value)
    with pytest.raises(lamina.ScenarioError, match=r"analysis\.t_end"):
        sc["analysis.t_end"] = -0.2
    with pytest.raises(lamina.ScenarioError, match=r"analysis\.t_end"):
        sc["analysis.t_end"] = "soon"
    with pytest.raises(lamina.ScenarioError, match="unknown field"):
        sc["material.stiffness"] = 3.0
    assert sc["analysis.t_end"] == 1.0, "a refused setting leaves the scenario as it was"
    sc["analysis.t_end"] = 0.2
    assert sc["analysis.t_end"] == 0.2 and sc["sensor.corner.point"] == [0.3, 0.3]
    assert sc["support[0].edge"] == "x0"
    # A setting switches like the command's option: B3 names rho_inf for
    # generalized-alpha, and switching to Verlet by a setting keeps the file valid.
    b3 = lamina.Scenario.load(str(root / "examples" / "b3.toml"))
    b3["analysis.integrator"] = "verlet"
    b3["analysis.integrator"] = "generalized-alpha"


def test_the_cli_takes_the_same_dotted_keys(root, cli, tmp_path):
    out = tmp_path / "cli"
    args = [cli, "run", str(root / "examples" / "b1.toml"), "--set", "plate.elements=[8, 8]", "--set",
            "analysis.t_end=0.02", "--set", "material.youngs_modulus=2e5", "--out", str(out)]
    subprocess.run(args, check=True, capture_output=True)
    sc = lamina.Scenario.load(str(root / "examples" / "b1.toml"))
    sc["plate.elements"] = [8, 8]
    sc["analysis.t_end"] = 0.02
    sc["material.youngs_modulus"] = 2e5
    _, table = read_csv(out / "sensors.csv")
    assert np.array_equal(lamina.run(sc).sensors["corner"], table[:, :4])
    bad = subprocess.run(args[:3] + ["--set", "material.youngs_modulus=-5"], capture_output=True, text=True)
    assert bad.returncode != 0
    assert "material.youngs_modulus (as overridden): must be a positive number" in bad.stderr, bad.stderr


def test_results_and_scenarios_pickle(b1_small, root, tmp_path):
    res = lamina.run(b1_small)
    back = pickle.loads(pickle.dumps(res))
    assert back.status == res.status and back.summary == res.summary
    assert np.array_equal(back.sensors["corner"], res.sensors["corner"])
    sc = pickle.loads(pickle.dumps(b1_small))
    assert sc.to_toml() == b1_small.to_toml()
    assert np.array_equal(lamina.run(sc).sensors["corner"], res.sensors["corner"])


def test_bodies_joints_and_a_drive_table_that_travels_with_its_scenario(root, tmp_path):
    # MB1's pendulum on a revolute driven by a table: the table is read at
    # load time and pickles with the scenario, so the files may go.
    table = tmp_path / "angle.csv"
    table.write_text("t,angle\n0,0\n0.1,0.05\n1,0.5\n")
    text = (root / "examples" / "mb1.toml").read_text()
    text = text.replace(
        'kind = "spherical"', 'kind = "revolute"\naxis = [0.0, 1.0, 0.0]\ndrive = { law = "table", file = "angle.csv" }'
    ).replace("t_end = 3.5", "t_end = 0.1")
    scenario = tmp_path / "driven.toml"
    scenario.write_text(text)
    blob = pickle.dumps(lamina.Scenario.load(str(scenario)))
    table.unlink()
    scenario.unlink()
    res = lamina.run(pickle.loads(blob))
    assert res.status == "ok", res.status
    bob = res.bodies["bob"]
    assert bob.shape == (11, 11) and bob[0, 1] == 0.5, "t, then x = 0.5 m at the start"
    pivot = res.joints["pivot"]
    assert {"t", "fx", "mz", "angle", "rate", "drive_torque"} <= set(pivot)
    assert abs(abs(pivot["angle"][-1]) - 0.05) < 1e-9, "the table's angle at t = 0.1 s"
    assert res.summary["joints"] and "driver_work" in res.energy


def test_static_and_modal_results(root):
    s = lamina.run(str(root / "examples" / "s1.toml"))
    assert s.status == "ok" and s.frequencies_hz is None
    assert len(s.load_steps) == s.summary["load_steps"].__len__() >= 1
    assert s.load_steps[-1]["factor"] == 1.0
    m = lamina.run(str(root / "examples" / "m1.toml"))
    assert m.status == "ok" and m.load_steps is None
    assert isinstance(m.frequencies_hz, np.ndarray) and len(m.frequencies_hz) == m.summary["modal"]["eigenvalues"].__len__()
    assert np.all(np.diff(m.frequencies_hz) >= 0) and m.frequencies_hz[0] > 0


def test_static_reactions_and_modal_frequencies_with_joints(root):
    # MB6 in statics: the clamp carries the plate's weight. Switched to a
    # modal analysis about that state, its first frequency is the steel
    # cantilever's, between the beam's 33.4 Hz and the plate strip's 35.0 Hz
    # (1.875^2 / (2 pi L^2) sqrt(stiffness / (rho h))).
    s = lamina.run(str(root / "examples" / "mb6.toml"))
    weight = 7850.0 * 0.01 * 0.5 * 0.2 * 9.81
    assert s.status == "ok" and abs(s.summary["joints"]["root"]["force"][2] / weight - 1.0) < 1e-12
    assert s.summary["bodies"]["base"]["position"][0] == pytest.approx(-0.05, abs=1e-12)
    text = (root / "examples" / "mb6.toml").read_text()
    modal = text.replace('kind = "static"\nload_steps = 2', 'kind = "modal"\nabout = "static"\nmodes = 2\nload_steps = 2')
    assert modal != text
    m = lamina.run(lamina.Scenario.from_toml(modal))
    rho_h, length = 7850.0 * 0.01, 0.5
    beam = 1.875**2 / (2 * np.pi * length**2) * np.sqrt(2.1e11 * 0.01**3 / 12 / rho_h)
    strip = beam / np.sqrt(1 - 0.3**2)
    assert m.status == "ok" and len(m.frequencies_hz) == 2
    assert 0.99 * beam < m.frequencies_hz[0] < 1.01 * strip, m.frequencies_hz


def test_several_plates_by_name(root):
    # MB4 (two plates hinged edge to edge, a body clamped to the left one)
    # for a few steps: positions are asked of a plate by name, and a plate
    # is set by its name as a dotted key.
    sc = lamina.Scenario.load(str(root / "examples" / "mb4.toml"))
    sc["analysis.t_end"] = 0.002
    sc["plate.right.elements"] = [4, 2]
    sim = lamina.Simulation(sc)
    sim.advance_to(0.002)
    # The hinge holds the right plate's edge x0 on the left plate's edge x1.
    a = sim.position([0.3, 0.1], plate="left")
    b = sim.position([0.0, 0.1], plate="right")
    assert np.max(np.abs(a - b)) < 1e-9, (a, b)
    with pytest.raises(ValueError, match="several plates"):
        sim.position([0.1, 0.1])
    with pytest.raises(ValueError, match="no plate named"):
        sim.position([0.1, 0.1], plate="middle")
    res = sim.result()
    assert res.summary["plates"]["right"]["elements"] == [4, 2]
    assert set(res.joints) == {"root", "fold"}
    with pytest.raises(lamina.ScenarioError, match="plate"):
        sc["plate.left.thickness"] = 0.5


def _combos(results):
    return [r.sensors["corner"] for r in results]


def test_sweep_serial_process_pool_and_dask_are_identical(b1_small, tmp_path):
    values = {"material.youngs_modulus": [1e5, 4e5], "analysis.dt": [2e-4, 1e-4]}
    b1_small["analysis.t_end"] = 0.02
    serial = lamina.sweep(b1_small, values)
    assert len(serial) == 4
    # itertools.product order, last key fastest: E = 1e5 twice, then 4e5.
    assert [r.summary["dt"] for r in serial] == [2e-4, 1e-4, 2e-4, 1e-4]
    assert not np.array_equal(serial[0].sensors["corner"], serial[2].sensors["corner"]), "E took effect"
    with ProcessPoolExecutor(max_workers=2) as pool:
        pooled = lamina.sweep(b1_small, values, executor=pool)
    for a, b in zip(_combos(serial), _combos(pooled)):
        assert np.array_equal(a, b)
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            dasked = lamina.sweep(b1_small, values, executor=client.get_executor())
    for a, b in zip(_combos(serial), _combos(dasked)):
        assert np.array_equal(a, b)
    with pytest.raises(lamina.ScenarioError, match="poisson_ratio"):
        lamina.sweep(b1_small, {"material.poisson_ratio": [0.3, 0.6]})
    out = tmp_path / "sweep"
    lamina.sweep(b1_small, {"material.youngs_modulus": [1e5, 2e5]}, out=out)
    assert sorted(os.listdir(out)) == ["0", "1"] and (out / "1" / "sensors.csv").exists()


@pytest.fixture
def ctrl_c():
    # Python's own Ctrl-C handler, as in an interactive shell: a process
    # started in the background by a non-interactive shell inherits SIGINT
    # ignored, and Python then installs no handler.
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_ctrl_c_interrupts_cleanly(root, tmp_path, ctrl_c):
    # B1 for 5 s of simulated time (some 10 s of computing), interrupted
    # after 1 s: the interrupt lands well inside the run on any machine.
    sc = lamina.Scenario.load(str(root / "examples" / "b1.toml"))
    sc["output.vtk"] = False
    sc["output.plots"] = False
    sc["analysis.t_end"] = 5.0
    out = tmp_path / "b1"
    timer = threading.Timer(1.0, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        r = lamina.run(sc, out=out)
        pytest.fail(f"the run ended without the interrupt: {r.status} after {time.monotonic() - start:.2f} s")
    assert time.monotonic() - start < 30
    summary = (out / "summary.json").read_text()
    assert '"status": "interrupted"' in summary
    header, table = read_csv(out / "sensors.csv")
    assert 0 < table.shape[0] < 501 and (out / "checkpoint.json").exists()
    # A simulation keeps its state and goes on.
    sim = lamina.Simulation(sc)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        sim.advance_to(5.0)
        pytest.fail(f"the simulation reached t = {sim.t} without the interrupt")
    t = sim.t
    assert 0 < t < 5.0
    assert sim.result().status == "interrupted"
    sim.advance_to(t + 0.01)
    assert sim.t > t


def test_runs_release_the_gil(b1_small):
    # While a run computes on another thread, this thread keeps running
    # Python code: it would be held up for the whole run with the GIL taken.
    from concurrent.futures import ThreadPoolExecutor

    b1_small["plate.elements"] = [25, 25]
    b1_small["analysis.t_end"] = 0.3
    ticks = 0
    with ThreadPoolExecutor(max_workers=1) as pool:
        future = pool.submit(lamina.run, b1_small)
        start = time.monotonic()
        while not future.done():
            ticks += 1
            time.sleep(0.001)
        elapsed = time.monotonic() - start
        assert future.result().status == "ok"
    assert elapsed > 0.2, "the run was long enough to tell"
    # At most one tick per millisecond; a run holding the GIL allows about one.
    assert ticks > 0.1 * elapsed / 0.001, (ticks, elapsed)
