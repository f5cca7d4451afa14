"""The compiled closed loop: equal to the reference ticks, bit-identical alone, batched and k steps at a time.

Two oracles, both test code: the NumPy engine the kernel replaced (``tests/oracle_engine.py``, the
per-axis designs through :mod:`controllers.discrete`) and the step-at-a-time reference loop
(``tests/reference_loop.py``, any :class:`~controllers.compensator.Compensator` record through its
public methods: the coupled designs and the static-thrust rig). Each kernel run here is compared with an
oracle flying an identically prepared run (same models, designs, noise), to 1e-9.
"""

import dataclasses
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import oracle_engine as engine
import pytest
from oracle_controllers import discrete_controller
from reference_loop import ReferenceLoop

from controllers.compensator import Compensator
from controllers.discrete import compensator
from controllers.tuning import load_tuning
from heli_mj.errors import InputError
from heli_mj.plant.params import Params
from heli_mj.plant.rig import load_rig
from heli_mj.sim import kernel, kernel_io
from heli_mj.sim import setup as sim_setup
from heli_mj.sim.batch import simulate_batch
from heli_mj.sim.scenario import load_scenario, table2_names
from heli_mj.sim.setup import SIGNALS, design_controllers, prepare_runs, resolve_options
from heli_mj.sim.simulate import simulate

ROOT = Path(__file__).resolve().parent.parent
TOL = 1e-9


def _prepare(opts_kw, *, params=None, seeds=None, offsets=None, mutate=None):
    opts = resolve_options(**opts_kw)
    plist = params or [Params()]
    prep = prepare_runs(
        opts=opts,
        params=plist,
        design_params=Params(),
        seeds=seeds or [opts.seed] * len(plist),
        initial_offsets=offsets,
    )
    if mutate is not None:
        mutate(prep)
    return prep


def _both(opts_kw, *, nthread=1, **kw):
    """The kernel's and the engine's record of two identically prepared sets of runs."""
    k = kernel.run(prep=_prepare(opts_kw, **kw), nthread=nthread)
    ep = _prepare(opts_kw, **kw)
    if len(ep.models) == 1:
        backend = engine.SingleBackend(ep.models[0], ep.datas[0])
    else:
        backend = engine.BatchBackend(ep.models, ep.datas, nthread=nthread)
    e = engine.run_engine(backend=backend, controllers=engine.oracle_controllers(ep), inp=ep.inputs)
    return k, e


def _assert_same(k, e):
    (ks, kq, kk, kst), (es, eq, ek, est) = k, e
    assert kst == est
    np.testing.assert_array_equal(kk, ek)
    for i, n in enumerate(kk):
        for key in SIGNALS:
            np.testing.assert_allclose(ks[key][i, :n], es[key][i, :n], rtol=0, atol=TOL, err_msg=key)
        np.testing.assert_allclose(kq[i, :n], eq[i, :n], rtol=0, atol=TOL)
        assert np.isnan(ks["phi"][i, n:]).all()  # nothing after a stop


CASES = [(name, rig) for rig in ("locked", "free") for name in table2_names()]
CASES += [(name, rig) for rig in ("locked", "free") for name in ("lqr-roll20", "lqservo-pitch20")]


@pytest.mark.parametrize(("name", "rig"), CASES)
def test_kernel_equals_the_numpy_engine(name, rig):
    """Table 2 (DOFB) on both rigs, and the LQR and LQ servo cases: the step at 1 s and 2 s after it."""
    k, e = _both({"scenario": name, "travel": rig, "duration": 3.0})
    assert k[3] == ["ok"]
    _assert_same(k, e)


#: Quanser's standard rig (static thrust, its own bodies), flown on its own design.
STANDARD = load_rig("quanser-standard").params()
REFERENCE_CASES = [
    ("roll+15", {"quantize": True, "noise_deg": 0.05, "seed": 3}),
    ("travel+30", {}),  # the coupled MIMO DOFB: one record on both channels
    ("pitch+15", {"controller": "travel-lqservo"}),
    ("roll+15", {"travel": "locked", "params": STANDARD}),
    ("lqservo-pitch20", {"params": STANDARD}),
    ("travel+30", {"params": STANDARD, "quantize": True, "noise_deg": 0.02, "seed": 2}),
]


@pytest.mark.parametrize(("name", "kw"), REFERENCE_CASES)
def test_kernel_equals_the_reference_loop(name, kw):
    """The coupled designs and the static-thrust rig, which the engine does not fly: the step-at-a-time oracle."""
    kw = dict(kw)
    p = kw.pop("params", Params())
    opts = resolve_options(scenario=name, duration=2.5, **kw)

    def prep():
        return prepare_runs(opts=opts, params=[p], design_params=p, seeds=[opts.seed])

    sig, _, _, status = kernel.run(prep=prep(), nthread=1)
    assert status == ["ok"]
    ref = ReferenceLoop(prep())
    rows = []
    for _ in range(opts.n + 1):
        q = ref.data.qpos
        rows.append([float(q[ref.idx.qpos[j]]) if j in ref.idx.qpos else 0.0 for j in ("roll", "pitch", "travel")])
        ref.step()
        rows[-1] += [ref.last["V_front"], ref.last["V_back"], ref.last["phi_meas"], ref.last["theta_meas"]]
    got = np.array(rows)
    for j, key in enumerate(("phi", "theta", "psi", "V_front", "V_back", "phi_meas", "theta_meas")):
        np.testing.assert_allclose(sig[key][0], got[:, j], rtol=0, atol=TOL, err_msg=key)
    assert np.ptp(got[:, :3], axis=0).max() > 1e-3  # the comparison is not between two hovers


@pytest.mark.parametrize(
    "opts",
    [
        {"scenario": "roll+15", "travel": "free", "duration": 1.5, "noise_deg": 0.05, "quantize": True},
        {"scenario": "pitch+15", "controller": "travel-dofb", "duration": 1.5, "control_period": 0.004},
        {"scenario": "encoder-frozen-pitch", "duration": 9.0},  # faults and alarms carried across calls
    ],
)
def test_advancing_k_steps_at_a_time_is_the_whole_run(opts):
    """``flight`` + ``advance`` in uneven windows records bit for bit what one ``run`` records."""
    prep = _prepare(opts)
    whole_prep = _prepare(opts)
    sig, qpos, kept, status = kernel.run(prep=whole_prep, nthread=1)
    inp = prep.inputs
    fl = kernel.flight(prep=prep)
    fl.last = inp.n
    refs = np.stack([np.asarray(inp.refs[r])[:, 0] for r in kernel.REFERENCE_NAMES], axis=1)
    parts, qparts, sizes = [], [], [1, 2, 7, 33, 500]
    j = 0
    while fl.k <= inp.n and fl.code == 0:
        steps = min(sizes[j % len(sizes)], inp.n + 1 - fl.k)
        j += 1
        ticks = fl.ticks(steps)
        rec = np.empty((len(SIGNALS), 1, steps))
        qrec = np.empty((1, steps, fl.model.nq))
        noise = inp.noise[ticks] if inp.noise is not None else None
        flown = kernel.advance(flight=fl, steps=steps, refs=refs[ticks], noise=noise, record=rec, qpos=qrec)
        parts.append(rec[:, :, :flown])
        qparts.append(qrec[:, :flown])
    got = np.concatenate(parts, axis=2)
    assert [fl.status] == status
    assert fl.kept == kept[0]
    assert fl.alarms == whole_prep.alarms[0]
    for r, key in enumerate(SIGNALS):
        np.testing.assert_array_equal(got[r, 0], sig[key][0, : got.shape[2]], err_msg=key)
    np.testing.assert_array_equal(np.concatenate(qparts, axis=1)[0], qpos[0, : got.shape[2]])


def test_batched_kernel_equals_the_batched_engine_with_every_input_per_run():
    """Different plants, seeds and initial offsets, quantised noisy sensors, on two threads."""
    plants = [Params(L_p=0.05, M_q=0.3), Params(), Params(m=1.2, M=3.6, L_p=0.02)]
    offsets = [(0.0, 0.0), (math.radians(2.0), math.radians(-1.0)), (0.0, math.radians(0.5))]
    opts = {"scenario": "roll+15", "travel": "free", "duration": 2.0, "quantize": True, "noise_deg": 0.02}
    k, e = _both(opts, params=plants, seeds=[1, 2, 3], offsets=offsets, nthread=2)
    _assert_same(k, e)


def test_one_run_alone_and_inside_a_batch_are_bit_identical():
    plants = [Params(L_p=0.05, M_q=0.3), Params(), Params(m=1.2, M=3.6, L_p=0.02)]
    kw = {"scenario": "roll+15", "travel": "free", "duration": 1.5, "noise_deg": 0.05, "quantize": True}
    batch = simulate_batch(params=plants, seeds=[4, 5, 6], keep_qpos=True, nthread=2, **kw)
    for p, s, b in zip(plants, [4, 5, 6], batch, strict=True):
        single = simulate(params=p, design_params=Params(), seed=s, **kw)
        assert b.status == single.status
        for key in single.signals:
            np.testing.assert_array_equal(b[key], single[key], err_msg=key)
        np.testing.assert_array_equal(b.qpos, single.qpos)


def test_record_memory_is_reused_only_once_nothing_refers_to_it():
    kernel_io.POOL.clear()
    opts = {"scenario": "roll+15", "travel": "locked", "duration": 1.5}
    a = kernel.run(prep=_prepare(opts), nthread=1)[0]
    kept = {key: v.copy() for key, v in a.items()}
    b = kernel.run(prep=_prepare({**opts, "scenario": "pitch+15"}), nthread=1)[0]
    assert not np.shares_memory(a["phi"], b["phi"])
    for key, v in kept.items():
        np.testing.assert_array_equal(a[key], v, err_msg=key)  # the second run did not write over the first
    address = a["phi"].base.ctypes.data
    del a
    c = kernel.run(prep=_prepare(opts), nthread=1)[0]
    assert c["phi"].base.ctypes.data == address  # the first run's memory, free again, is reused
    assert not np.shares_memory(b["phi"], c["phi"])


def test_record_pool_stays_within_its_budget(monkeypatch):
    kernel_io.POOL.clear()
    one_run = len(SIGNALS) * 1501 * 8  # a 1.5-s run's record, bytes
    monkeypatch.setattr(kernel_io, "POOL_BYTES", int(2.5 * one_run))
    opts = {"scenario": "roll+15", "travel": "locked"}
    kept = [kernel.run(prep=_prepare({**opts, "duration": 1.5}), nthread=1)[0] for _ in range(2)]
    assert kernel_io.POOL.nbytes == 2 * one_run
    third = kernel.run(prep=_prepare({**opts, "duration": 1.5}), nthread=1)[0]  # no room: not pooled
    assert kernel_io.POOL.nbytes == 2 * one_run
    del kept, third
    longer = kernel.run(prep=_prepare({**opts, "duration": 2.0}), nthread=1)[0]  # evicts free buffers to fit
    assert kernel_io.POOL.nbytes <= kernel_io.POOL_BYTES
    assert np.isfinite(longer["phi"]).all()
    kernel_io.POOL.clear()


def test_bad_thread_counts_are_refused():
    with pytest.raises(InputError, match="nthread=-1 must be an integer >= 0"):
        simulate_batch(scenario="roll+15", params=[Params()], duration=1.5, nthread=-1)
    assert kernel.threads(0) >= 1
    assert kernel.threads(3) == 3


def _vmax(limit):
    def mutate(prep):
        prep.inputs.vmax = limit
        prep.inputs.vmax_sim = np.full(len(prep.models), limit)

    return mutate


def test_saturation_clips_each_rotor_at_the_amplifier_limit():
    opts = {"scenario": "pitch+15", "travel": "locked", "duration": 4.0}
    k, e = _both(opts, mutate=_vmax(0.6))
    _assert_same(k, e)
    vf, vb = k[0]["V_front"][0], k[0]["V_back"][0]
    assert max(np.max(np.abs(vf)), np.max(np.abs(vb))) == pytest.approx(0.6, abs=1e-12)
    assert (np.isclose(np.abs(vf), 0.6) | np.isclose(np.abs(vb), 0.6)).mean() > 0.01
    free = kernel.run(prep=_prepare(opts), nthread=1)
    assert np.max(np.abs(free[0]["V_front"][0])) > 0.7  # the same run unclipped asks for more


def test_anti_windup_freezes_the_marked_states_while_saturated():
    """Pitch step with a 0.6 V amplifier: the frozen integrator overshoots less than a never-frozen one."""
    opts = {"scenario": "pitch+15", "travel": "locked", "duration": 8.0}
    frozen = kernel.run(prep=_prepare(opts, mutate=_vmax(0.6)), nthread=1)

    def windup(prep):
        _vmax(0.6)(prep)
        prep.compensators = {
            a: dataclasses.replace(c, freeze=np.zeros_like(c.freeze)) for a, c in prep.compensators.items()
        }

    wound = kernel.run(prep=_prepare(opts, mutate=windup), nthread=1)
    assert np.max(wound[0]["theta"][0]) > np.max(frozen[0]["theta"][0]) + math.radians(0.5)


def test_quantisation_rounds_to_encoder_counts():
    opts = {"scenario": "roll+15", "travel": "free", "duration": 2.0, "quantize": True}
    k, e = _both(opts)
    _assert_same(k, e)
    p = Params()
    for key, truth, counts in (("phi_meas", "phi", p.counts_roll), ("psi_meas", "psi", p.counts_travel)):
        step = 2 * math.pi / counts
        m = k[0][key][0]
        np.testing.assert_allclose(m / step, np.round(m / step), atol=1e-9)
        assert np.max(np.abs(m - k[0][truth][0])) <= step / 2 + 1e-12
        assert np.any(m != k[0][truth][0])


def test_noise_is_the_pre_drawn_sequence_added_at_each_tick():
    opts = {"scenario": "roll+15", "travel": "locked", "duration": 2.0, "noise_deg": 0.1, "seed": 7}
    k, e = _both(opts)
    _assert_same(k, e)
    prep = _prepare(opts)
    err = k[0]["phi_meas"][0] - k[0]["phi"][0]
    np.testing.assert_allclose(err, prep.inputs.noise[:, 0, 0], rtol=0, atol=1e-15)
    assert np.std(err) == pytest.approx(math.radians(0.1), rel=0.1)


def test_control_period_longer_than_the_timestep_holds_the_inputs():
    opts = {"scenario": "roll+15", "travel": "free", "duration": 2.0, "control_period": 0.005}
    k, e = _both(opts)
    _assert_same(k, e)
    v = k[0]["V_front"][0]
    ticks = np.arange(v.size) // 5
    changes = np.nonzero(np.diff(v))[0] + 1
    assert changes.size > 50
    assert np.all(changes % 5 == 0)  # only at control ticks
    np.testing.assert_array_equal(v, v[ticks * 5])


def _gravity(g):
    def mutate(prep):
        for m in prep.models:
            m.opt.gravity[2] = g

    return mutate


@pytest.mark.parametrize(
    ("g", "status"),
    [
        (-1e300, "nan: the state became non-finite at t=0.0020 s"),
        (-1e150, "unstable: |travel rate| exceeds 50 rad/s at t=0.0020 s"),
    ],
)
def test_divergence_stops_the_run_and_says_where_and_why(g, status, capfd):
    opts = {"scenario": "roll+15", "travel": "free", "duration": 1.5, "control_period": 0.05}
    k, e = _both(opts, mutate=_gravity(g))
    capfd.readouterr()  # MuJoCo's own warnings about the unstable state
    assert k[3] == [status]
    _assert_same(k, e)
    n = int(k[2][0])
    assert np.all(np.isfinite(k[0]["phi"][0, : n - 1]))


def test_travel_rate_limit_stops_a_healthy_run(monkeypatch):
    monkeypatch.setattr(sim_setup, "MAX_TRAVEL_RATE", 0.2)
    k, e = _both({"scenario": "pitch+15-roll20", "travel": "free", "duration": 3.0})
    assert k[3][0].startswith("unstable: |travel rate| exceeds 0.2 rad/s at t=")
    _assert_same(k, e)
    n = int(k[2][0])
    assert abs(k[0]["psi_dot"][0, n - 1]) > 0.2 >= np.max(np.abs(k[0]["psi_dot"][0, : n - 1]))


def test_a_non_finite_controller_output_stops_the_run():
    """The roll sensor reads NaN from tick 500 on; the strictly proper DOFB passes it to u one tick later."""

    def failing(prep):
        inp = prep.inputs
        noise = np.zeros((inp.n // inp.every + 1, len(prep.models), 3))
        noise[500:, :, 0] = np.nan
        inp.noise = noise

    k, e = _both({"scenario": "roll+15", "travel": "locked", "duration": 1.5}, mutate=failing)
    assert k[3] == ["nan: the controller's output became non-finite at t=0.5010 s"]
    _assert_same(k, e)


@pytest.mark.parametrize("controller", ["lqr", "lqservo", "dofb"])
def test_compensator_record_equals_the_discrete_controller(controller):
    rng = np.random.default_rng(1)
    design = design_controllers(controller=controller, tuning=load_tuning("table3"), params=Params())["pitch"]
    comp = compensator(design=design, period=0.002)
    ctrl = discrete_controller(design=design, period=0.002)

    def measured(y, x):
        return [y if m == "y" else x[int(m[1:])] for m in comp.measures]

    r, y, x, u = 0.1, 0.05, rng.normal(size=3), 0.3
    ctrl.initialize(r=r, y=y, x=x, u=u)
    z = comp.initial_state(r=r, y=measured(y, x), u=u)
    if controller != "lqr":
        assert comp.output(z=z, r=r, y=measured(y, x)) == pytest.approx(u, abs=1e-12)  # bumpless
    for k in range(20):
        r, y, x = rng.normal(), rng.normal(), rng.normal(size=3)
        u_c = float(ctrl.output(r=r, y=y, x=x))
        assert comp.output(z=z, r=r, y=measured(y, x)) == pytest.approx(u_c, abs=1e-12)
        sat = k % 3 == 0
        ctrl.update(r=r, y=y, u_applied=0.5 * u_c, saturated=np.array(sat))
        z = comp.update(z=z, r=r, y=measured(y, x), u_applied=0.5 * u_c, saturated=sat)
        np.testing.assert_allclose(z, ctrl.state.reshape(-1), rtol=0, atol=1e-12)


def test_a_new_controller_is_data_the_kernel_runs_unchanged():
    """A static proportional law on the measured roll angle, u = kp (r - y), never seen by the kernel before."""
    kp = 2.0

    def proportional(prep):
        prep.compensators = {
            **prep.compensators,
            "roll": Compensator(
                period=prep.compensators["roll"].period,
                references=("roll",),
                measures=("phi_meas",),
                outputs=("V_cyc",),
                Phi=np.zeros((0, 0)),
                G=np.zeros((0, 3)),
                H=np.zeros((1, 0)),
                D=np.array([[kp, -kp]]),
                freeze=np.zeros((0, 1), dtype=bool),
                Z0=np.zeros((0, 3)),
                states=(),
            ),
        }

    sig, _, _, status = kernel.run(
        prep=_prepare({"scenario": "roll+15", "travel": "locked", "duration": 1.5}, mutate=proportional), nthread=1
    )
    assert status == ["ok"]
    expected = kp * (sig["phi_ref"][0] - sig["phi_meas"][0])
    np.testing.assert_allclose(sig["V_cyc"][0], expected, rtol=0, atol=1e-12)
    assert np.all(np.isnan(sig["est_phi"][0]))  # no estimate in this design
    assert np.all(np.isfinite(sig["est_theta"][0]))  # the pitch DOFB's


def test_compensator_rejects_malformed_records():
    good = compensator(
        design=design_controllers(controller="dofb", tuning=load_tuning("table3"), params=Params())["roll"], period=1e-3
    )
    with pytest.raises(ValueError, match="measure '2theta' is not valid"):
        dataclasses.replace(good, measures=("2theta",))
    with pytest.raises(ValueError, match=r"G has shape \(4, 3\); expected \(4, 4\)"):
        dataclasses.replace(good, measures=("y", "x0"))
    with pytest.raises(ValueError, match="period=0"):
        dataclasses.replace(good, period=0)


def test_the_oracles_are_not_on_the_production_path():
    code = (
        "import sys\n"
        "from heli_mj.sim.batch import simulate_batch\n"
        "from heli_mj.sim.simulate import simulate\n"
        "from heli_mj.plant.params import Params\n"
        "simulate(scenario='roll+15', travel='locked', duration=1.5)\n"
        "simulate_batch(scenario='roll+15', params=[Params()] * 2, duration=1.5)\n"
        "print('heli_mj.sim.kernel' in sys.modules, any('oracle' in m or 'reference_loop' in m for m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.split() == ["True", "False"]


@pytest.mark.slow
def test_a_read_only_install_caches_the_kernel_in_the_user_cache(tmp_path):
    """A copy of the package in a read-only directory compiles into ``$XDG_CACHE_HOME/heli-mj/numba``."""
    site = tmp_path / "site"
    skip = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    shutil.copytree(ROOT / "heli_mj", site / "heli_mj", ignore=skip)
    shutil.copytree(ROOT / "controllers", site / "controllers", ignore=skip)
    shutil.copytree(ROOT / "models", site / "heli_mj" / "models")
    for d, _, files in os.walk(site):
        for f in files:
            os.chmod(os.path.join(d, f), 0o444)
        os.chmod(d, 0o555)
    cache = tmp_path / "cache"
    env = {**os.environ, "PYTHONPATH": str(site), "XDG_CACHE_HOME": str(cache), "MUJOCO_GL": "egl"}
    env.pop("NUMBA_CACHE_DIR", None)
    code = (
        "import pathlib, sys\n"
        "from heli_mj.sim import kernel\n"
        "from heli_mj.sim.simulate import simulate\n"
        "here = pathlib.Path(kernel.__file__).parent\n"
        "try:\n"
        "    (here / 'probe').write_text('x')\n"
        "    print('writable')\n"
        "except OSError:\n"
        "    print('read-only')\n"
        "r = simulate(scenario='roll+15', travel='locked', duration=1.5)\n"
        "print(here)\n"
        "print(kernel.CACHE_DIR)\n"
        "print(r.status)\n"
    )
    cmd = [sys.executable, "-c", code]
    if os.geteuid() == 0:  # root ignores permission bits: mount the copy read-only in a private namespace
        if shutil.which("unshare") is None:
            pytest.skip("running as root without unshare: cannot make a directory read-only")
        mount = 'mount --bind "$0" "$0" && mount -o remount,bind,ro "$0" "$0" && exec "$@"'
        cmd = ["unshare", "-rm", "sh", "-c", mount, str(site), *cmd]
    out = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = out.stdout.split()
    assert lines[0] == "read-only"
    assert Path(lines[1]) == site / "heli_mj" / "sim"
    assert Path(lines[2]) == cache / "heli-mj" / "numba"
    assert lines[3] == "ok"
    assert list((cache / "heli-mj" / "numba").rglob("*.nbi")), "no kernel cached in the user cache directory"
    assert not list(site.rglob("*.nbi"))


def _stack(a, b):
    """Two compensators as one MIMO record on both channels (block diagonal, columns by name)."""
    refs, meas, outs = (*a.references, *b.references), (*a.measures, *b.measures), (*a.outputs, *b.outputs)
    cols = (*refs, *meas, *outs)
    nz = a.nz + b.nz

    def place(c, m, names, width):
        out = np.zeros((m.shape[0], width))
        for j, name in enumerate(names):
            out[:, cols.index(name) if width == len(cols) else (*refs, *meas).index(name)] = m[:, j]
        return out

    G = np.vstack([place(c, c.G, (*c.references, *c.measures, *c.outputs), len(cols)) for c in (a, b)])
    Z0 = np.vstack([place(c, c.Z0, (*c.references, *c.measures, *c.outputs), len(cols)) for c in (a, b)])
    D = np.vstack([place(c, c.D, (*c.references, *c.measures), len(refs) + len(meas)) for c in (a, b)])
    H = np.zeros((2, nz))
    H[0, : a.nz], H[1, a.nz :] = a.H[0], b.H[0]
    Phi = np.zeros((nz, nz))
    Phi[: a.nz, : a.nz], Phi[a.nz :, a.nz :] = a.Phi, b.Phi
    freeze = np.zeros((nz, 2), dtype=bool)
    freeze[: a.nz, 0], freeze[a.nz :, 1] = a.freeze[:, 0], b.freeze[:, 0]
    return Compensator(
        period=a.period,
        references=refs,
        measures=meas,
        outputs=outs,
        Phi=Phi,
        G=G,
        H=H,
        D=D,
        freeze=freeze,
        Z0=Z0,
        states=(*(f"roll_{s}" for s in a.states), *(f"pitch_{s}" for s in b.states)),
        estimate=(*a.estimate, *(a.nz + i for i in b.estimate)),
        estimates=(*a.estimates, *b.estimates),
    )


@pytest.mark.parametrize("controller", ["dofb", "lqservo"])
def test_one_mimo_compensator_on_both_channels_equals_the_oracle(controller):
    """The two axes' designs stacked into one two-channel record: the kernel's MIMO path, against the oracle."""

    def stacked(prep):
        prep.compensators = {"both": _stack(prep.compensators["roll"], prep.compensators["pitch"])}

    opts = {"scenario": "roll+15-pitch10", "travel": "free", "duration": 3.0, "control_period": 0.002}
    k, e = _both({**opts, "scenario": load_scenario("roll+15-pitch10").with_controller(controller)}, mutate=stacked)
    _assert_same(k, e)
    assert np.isfinite(k[0]["est_theta"]).all() == (controller == "dofb")
    per_axis = kernel.run(
        prep=_prepare({**opts, "scenario": load_scenario("roll+15-pitch10").with_controller(controller)}), nthread=1
    )
    np.testing.assert_array_equal(per_axis[0]["phi"], k[0]["phi"])  # the same sums in the same order


def test_sample_times_are_step_counts_times_the_timestep():
    """``time[k]`` is exactly ``k h`` (MuJoCo's own clock accumulates rounding: 20.00000000000146 after 20 s)."""
    import numpy as np

    from heli_mj.sim.simulate import simulate

    r = simulate(scenario="roll+15", travel="locked", duration=20.0)
    h = r.info.timestep_s
    assert np.array_equal(r.time, np.arange(r.n) * h)
    assert r.time[-1] == 20.0


def test_the_cache_is_keyed_by_the_constants_the_tick_takes_from_other_modules():
    """numba keys its cache on tick.py alone: the directory is named after the signal list and the rest."""
    from heli_mj.sim import tick

    assert kernel.CACHE_KEY == tick.CACHE_KEY
    assert tick.SIGNALS is SIGNALS
    assert SIGNALS in tick._IMPORTED
    for helper in (tick.advance, tick.begin):
        assert f"kernel-{tick.CACHE_KEY}" in str(helper.stats.cache_path)
    assert [tick._R_TIME, tick._R_PSI_REF] == [SIGNALS.index("time"), SIGNALS.index("psi_ref")]
