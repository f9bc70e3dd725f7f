"""Checkpoint and resume: atomic files, refused mismatches, kill (SIGTERM, SIGKILL) and resume."""

import logging
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.model.params import Params
from vesiflow.runs import checkpoint as ckpt
from vesiflow.runs.simulate import Observer, simulate

GRID = Grid(16)
PHI0 = shapes.prolate(GRID, tau=0.95, R0=0.18)
PARAMS = dict(t_end=2e-4, dt=5e-6, diagnostics_every=4, output_interval=1e-4, checkpoint_every_steps=5)


class Crash(Observer):
    """Simulates a crash (e.g. a node failure) after ``at`` steps."""

    def __init__(self, at):
        self.at = at

    def observe(self, stepper, state, dt):
        if state.step == self.at:
            raise RuntimeError("node lost")


def test_save_load_and_mismatch(tmp_path):
    from vesiflow.model.stepping import State

    state = State(phi=PHI0.copy(), u=tuple(np.full(s, 0.5) for s in ((17, 16, 16), (16, 17, 16), (16, 16, 17))),
                  p=np.ones(GRID.shape), t=1.5e-4, step=30, r0=np.ones(GRID.shape))
    fp = ckpt.fingerprint(PHI0, GRID, Params(**PARAMS))
    path = ckpt.save(tmp_path / "c.npz", state, fp, {"time": np.arange(3.0)}, {})
    back, diag, snaps = ckpt.load(path, fp)
    assert back.step == 30 and back.t == 1.5e-4
    np.testing.assert_array_equal(back.phi, state.phi)
    np.testing.assert_array_equal(back.u[2], state.u[2])
    np.testing.assert_array_equal(diag["time"], np.arange(3.0))
    # only parameters that change the solution enter the fingerprint
    assert ckpt.fingerprint(PHI0, GRID, Params(**{**PARAMS, "t_end": 1.0})) == fp
    other = ckpt.fingerprint(PHI0, GRID, Params(**{**PARAMS, "We": 2e-4}))
    with pytest.raises(ckpt.CheckpointMismatch, match="other inputs or parameters"):
        ckpt.load(path, other)


def test_failed_checkpoint_write_keeps_the_previous_one(tmp_path, monkeypatch):
    from vesiflow.model.stepping import State

    state = State(phi=PHI0, u=(np.zeros(1),) * 3, p=np.zeros(1))
    path = ckpt.save(tmp_path / "c.npz", state, "fp")
    before = path.read_bytes()

    def disk_full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", disk_full)
    with pytest.raises(OSError, match="No space left"):
        ckpt.save(path, state, "fp")
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.npz"]


def test_crash_and_resume_equals_the_uninterrupted_run(tmp_path, capsys, caplog):
    reference = simulate(PHI0, GRID, PARAMS, threads=1)
    path = tmp_path / "run.ckpt.npz"
    with pytest.raises(RuntimeError, match="node lost"):
        simulate(PHI0, GRID, PARAMS, threads=1, checkpoint=path, observers=[Crash(23)])
    saved = ckpt.load(path)[0]
    assert saved.step == 20  # the last checkpoint before the crash
    capsys.readouterr()
    with caplog.at_level(logging.INFO, logger="vesiflow"):
        resumed = simulate(PHI0, GRID, PARAMS, threads=1, checkpoint=path)
    # the resumed run says so, on stderr and in the log: which checkpoint, step and time
    said = f"resuming from checkpoint {path}: step 20, t = {saved.t:.6g} of t_end = {PARAMS['t_end']:.6g}"
    assert f"vesiflow: {said}" in capsys.readouterr().err
    assert said in caplog.messages
    assert not path.exists()  # removed once the run is complete
    # same steps, same diagnostics records; fields equal to round-off (FFTW plans may differ)
    np.testing.assert_array_equal(resumed.step, reference.step)
    np.testing.assert_allclose(resumed.time, reference.time, rtol=1e-14)
    np.testing.assert_allclose(resumed.phi, reference.phi, rtol=0, atol=1e-6)  # float32 snapshots
    np.testing.assert_allclose(resumed.energy, reference.energy, rtol=1e-10)
    # a checkpoint of other parameters is refused, never reused
    with pytest.raises(RuntimeError):
        simulate(PHI0, GRID, PARAMS, threads=1, checkpoint=path, observers=[Crash(8)])
    with pytest.raises(ckpt.CheckpointMismatch):
        simulate(PHI0, GRID, {**PARAMS, "Wc": 0.4}, threads=1, checkpoint=path)


def test_fingerprint_of_an_earlier_version_still_matches():
    # computed by the code of commit 2c8b4d2, before bending_form, weno_weights and filter_order
    # existed: at their defaults (the solver of then) they leave the fingerprint as it was; set
    # otherwise they change it
    grid = Grid(16)
    phi = shapes.sphere(grid, 0.3)
    assert ckpt.fingerprint(phi, grid, Params(filter_order=0)) == \
        "9e65cc538181273057a62f024c67c0485ceafd33eca1f1dda4554b88a68f7428"
    assert ckpt.fingerprint(phi, grid, Params(time_stepping="stabilised", dt_gain=300.0, filter_order=0)) == \
        "151e7e2ce64abb527b4c23720fffdcaae6cf0c4cae035076e4e9dc790d313e62"
    assert ckpt.fingerprint(phi, grid, Params(filter_order=16)) != ckpt.fingerprint(phi, grid, Params())
    assert ckpt.fingerprint(phi, grid, Params(weno_weights="z")) != ckpt.fingerprint(phi, grid, Params())
    assert ckpt.fingerprint(phi, grid, Params(bending_form="eq2")) != ckpt.fingerprint(phi, grid, Params())
    # constraint_area plays no part without the constraint: a run without one resumes whatever it
    # says; with one, the old checkpoints were of the "regularised" constraint
    kappa = {"time_stepping": "stabilised", "area_constraint": 1e6}
    assert ckpt.fingerprint(phi, grid, Params(constraint_area="corrected")) == ckpt.fingerprint(phi, grid, Params())
    assert ckpt.fingerprint(phi, grid, Params(constraint_area="corrected", **kappa)) != \
        ckpt.fingerprint(phi, grid, Params(**kappa))
    for kw in ({"stabiliser_symbol": "selective"}, {"stabiliser_margin": 0.5}, {"time_accuracy": 0.05},
               {"time_stepping": "stabilised", "semi_implicit": True}, {"semi_implicit_bending": 2.0},
               {"elastic_r0_transport": True}):
        assert ckpt.fingerprint(phi, grid, Params(**kw)) != ckpt.fingerprint(phi, grid, Params())


def test_recorder_restores_a_checkpoint_without_the_newer_diagnostics():
    # a checkpoint written before the marching-cubes diagnostics existed: those restore as NaN
    # for the old rows, the old drift references are kept, the missing ones come from the
    # first new row
    from vesiflow.runs import diagnostics
    from vesiflow.runs.simulate import DiagnosticsRecorder
    rec = DiagnosticsRecorder(every=5)
    old = {"time": np.array([0.0, 1e-5])}
    for name in diagnostics.VARIABLES:
        if not name.endswith("_mesh"):
            old[name] = np.array([1.0, 2.0])
    old["reference_area"], old["reference_volume"] = np.float64(0.5), np.float64(0.03)
    rec.restore(old)
    assert np.isnan(rec.rows[1]["area_mesh"]) and rec.rows[1]["area"] == 2.0
    assert rec.reference == {"area": 0.5, "volume": 0.03}
    from vesiflow.model.stepping import Stepper
    stepper = Stepper(GRID, Params.from_dict(PARAMS), threads=1)
    state = stepper.initial_state(PHI0)
    state.t = 2e-5
    rec._record(stepper, state, 1e-5)
    assert rec.reference["area"] == 0.5 and rec.reference["area_mesh"] == rec.rows[-1]["area_mesh"] > 0
    assert rec.rows[-1]["area_drift_mesh"] == 0.0
    again = DiagnosticsRecorder(every=5)
    again.restore(rec.export())
    assert again.reference == rec.reference and len(again.rows) == 3


def _cli_run(tmp_path, init, out, steps_per_ckpt=5, t_end=1e-3):
    params = tmp_path / "p.yaml"
    params.write_text(f"t_end: {t_end}\ndt: 5.0e-6\ndiagnostics_every: 10\ncheckpoint_every_steps: {steps_per_ckpt}\n")
    return [sys.executable, "-m", "vesiflow.cli", "run", str(init), "--params", str(params), "--threads", "1",
            "-o", str(out)]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_kill_and_resume(tmp_path, sig):
    from vesiflow.runs.cases import CaseSpec, checkpoint_path, write_initial_shape

    init = tmp_path / "init.nc"
    with pytest.warns(UserWarning):
        write_initial_shape(CaseSpec("prolate", 0.95, 16, 0.18), init)
    ref_out, out = tmp_path / "ref" / "run.nc", tmp_path / "run.nc"
    ref_out.parent.mkdir()
    assert subprocess.run(_cli_run(tmp_path, init, ref_out), capture_output=True).returncode == 0
    proc = subprocess.Popen(_cli_run(tmp_path, init, out), stderr=subprocess.PIPE, text=True)
    ck = checkpoint_path(out)
    deadline = time.monotonic() + 120
    while not ck.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert ck.exists(), "no checkpoint appeared"
    time.sleep(0.3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    if sig == signal.SIGTERM:
        assert proc.returncode == 3 and "checkpoint written" in err, err
    else:
        assert proc.returncode == -signal.SIGKILL
    assert ck.exists() and not out.exists()  # nothing at the final name, the checkpoint kept
    assert out.with_name("run.diagnostics.tsv").exists()  # the live diagnostics so far
    saved = ckpt.load(ck)[0]
    again = subprocess.run(_cli_run(tmp_path, init, out), capture_output=True, text=True)
    assert again.returncode == 0
    assert f"vesiflow: resuming from checkpoint {ck}: step {saved.step}, t = {saved.t:.6g}" in again.stderr
    a, b = xr.load_dataset(out), xr.load_dataset(ref_out)
    np.testing.assert_array_equal(a.step, b.step)
    np.testing.assert_allclose(a.phi, b.phi, rtol=0, atol=1e-6)
    np.testing.assert_allclose(a.energy, b.energy, rtol=1e-10)
    assert not ck.exists()


def test_disk_full_at_the_end_keeps_the_finished_run_in_the_checkpoint(tmp_path, monkeypatch):
    from vesiflow.runs import cases
    from vesiflow.runs.cases import CaseSpec, checkpoint_path, run_case, write_initial_shape

    init, out = tmp_path / "init.nc", tmp_path / "run.nc"
    with pytest.warns(UserWarning):
        write_initial_shape(CaseSpec("prolate", 0.95, 16, 0.18), init)
    real = cases.write_netcdf

    def disk_full(ds, path, **kw):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cases, "write_netcdf", disk_full)
    with pytest.raises(OSError, match="No space left"):
        run_case(init, PARAMS, out, threads=1)
    assert checkpoint_path(out).exists() and not out.exists()
    monkeypatch.setattr(cases, "write_netcdf", real)
    run_case(init, PARAMS, out, threads=1)  # resumes at t_end: no step is repeated
    assert xr.load_dataset(out).step.values[-1] == 40 and not checkpoint_path(out).exists()


def test_progress_bar_on_a_terminal(capsys):
    from vesiflow.runs.simulate import ProgressLogger

    simulate(PHI0, GRID, {**PARAMS, "t_end": 5e-5}, threads=1,
             observers=[ProgressLogger(5e-5, every_seconds=0.0, tty=True)])
    err = capsys.readouterr().err
    assert "\r[" in err and "steps/s ETA" in err and "100.0%" in err


@pytest.mark.parametrize("spread", [False, True])
def test_resume_with_redistancing_equals_the_uninterrupted_run(tmp_path, spread):
    """Redistancing every 3 steps (issue 17): the checkpoint keeps the count and the zero-set
    shift (State.extras), and a resumed run repeats the uninterrupted one's records. Spread
    (``redistance_spread``, every 4 steps), the checkpoint at step 20 falls inside a spread (the
    check at step 20 applied one of its 4 increments) and keeps the 3 pending ones."""
    every = 4 if spread else 3
    params = {**PARAMS, "redistance_every": every, "redistance_spread": spread}
    reference = simulate(PHI0, GRID, params, threads=1)
    assert int(reference.redistance_count[-1]) == 40 // every
    path = tmp_path / "run.ckpt.npz"
    with pytest.raises(RuntimeError, match="node lost"):
        simulate(PHI0, GRID, params, threads=1, checkpoint=path, observers=[Crash(23)])
    state = ckpt.load(path)[0]
    assert state.step == 20 and state.extras["redistance_count"] == 20 // every
    if spread:
        assert state.extras["redistance_left"] == 3 and state.extras["redistance_dphi"].shape == GRID.shape
    resumed = simulate(PHI0, GRID, params, threads=1, checkpoint=path)
    np.testing.assert_array_equal(resumed.redistance_count, reference.redistance_count)
    np.testing.assert_allclose(resumed.redistance_shift, reference.redistance_shift, rtol=1e-10)
    np.testing.assert_allclose(resumed.energy, reference.energy, rtol=1e-10)
    np.testing.assert_allclose(resumed.phi, reference.phi, rtol=0, atol=1e-6)


def test_resume_with_ab2_equals_the_uninterrupted_run(tmp_path):
    """``transport_scheme: ab2``: the checkpoint keeps the tendencies of the step before
    (State.extras ``ab2_*``), so the resumed run repeats the uninterrupted one's energies; resumed
    from a checkpoint stripped of them (its first step then Euler's), it does not."""
    params = {**PARAMS, "transport_scheme": "ab2"}
    reference = simulate(PHI0, GRID, params, threads=1)
    euler = simulate(PHI0, GRID, PARAMS, threads=1)
    assert np.max(np.abs(reference.energy.values / euler.energy.values - 1)) > 1e-8
    path = tmp_path / "run.ckpt.npz"
    with pytest.raises(RuntimeError, match="node lost"):
        simulate(PHI0, GRID, params, threads=1, checkpoint=path, observers=[Crash(23)])
    state, diag, snaps = ckpt.load(path)
    assert state.step == 20 and {"ab2_dt", "ab2_box", "ab2_phi", "ab2_r0"} <= set(state.extras)
    fp = str(np.load(path)["fingerprint"])
    stripped = tmp_path / "stripped.ckpt.npz"
    state.extras = {k: v for k, v in state.extras.items() if not k.startswith("ab2_")}
    ckpt.save(stripped, state, fp, diag, snaps)
    resumed = simulate(PHI0, GRID, params, threads=1, checkpoint=path)
    np.testing.assert_allclose(resumed.energy, reference.energy, rtol=1e-10)
    np.testing.assert_allclose(resumed.phi, reference.phi, rtol=0, atol=1e-6)
    other = simulate(PHI0, GRID, params, threads=1, checkpoint=stripped)
    assert np.max(np.abs(other.energy.values / reference.energy.values - 1)) > 1e-9


def test_resume_keeps_the_bias_of_the_constraint_area(tmp_path):
    """With the measured area held (``constraint_area: corrected``) the state carries the bias of
    the held area and its ramp (``extras["area_bias"]``, measured every
    stepping.AREA_BIAS_EVERY = 25 steps): the checkpoint at step 30 falls inside a ramp, and the
    resumed run repeats the uninterrupted one (the explicit scheme at this dt: the constraint
    force uses the held area, whose bias a fresh start would re-measure)."""
    params = {**PARAMS, "area_constraint": 1e3, "constraint_area": "corrected", "t_end": 3e-4}
    reference = simulate(PHI0, GRID, params, threads=1)
    path = tmp_path / "run.ckpt.npz"
    with pytest.raises(RuntimeError, match="node lost"):
        simulate(PHI0, GRID, params, threads=1, checkpoint=path, observers=[Crash(33)])
    state = ckpt.load(path)[0]
    assert state.step == 30 and state.extras["area_bias"].shape == (2,) and state.extras["area_bias"][1] != 0.0
    resumed = simulate(PHI0, GRID, params, threads=1, checkpoint=path)
    np.testing.assert_allclose(resumed.area_constraint_energy, reference.area_constraint_energy, rtol=1e-10)
    np.testing.assert_allclose(resumed.energy, reference.energy, rtol=1e-10)
    np.testing.assert_allclose(resumed.phi, reference.phi, rtol=0, atol=1e-6)


def test_resume_keeps_the_window_of_max_velocity_steps(tmp_path):
    """``max_velocity_steps`` of a row covers the steps since the previous row; a checkpoint
    written between two rows (every 5 steps, rows every 4: at step 15, between rows 12 and 16)
    keeps that window's maximum so far, and the resumed run records the same values."""
    reference = simulate(PHI0, GRID, PARAMS, threads=1)
    path = tmp_path / "run.ckpt.npz"
    with pytest.raises(RuntimeError, match="node lost"):
        simulate(PHI0, GRID, PARAMS, threads=1, checkpoint=path, observers=[Crash(18)])
    assert ckpt.load(path)[0].step == 15
    resumed = simulate(PHI0, GRID, PARAMS, threads=1, checkpoint=path)
    np.testing.assert_allclose(resumed.max_velocity_steps, reference.max_velocity_steps, rtol=1e-10)
