"""Restart state (fossph.restart): RunState's entries are Simulation.state(), validated_state reads
them back exactly and names a bad entry."""

import numpy as np
import pytest
from helpers import StopAfter

import fossph as fs
from fossph.restart import RunState, validated_state
from fossph.runner import MAX_STEPS


def rod(n=21):
    p = fs.interval(n)
    return fs.HeatModel(p, fs.Material(1.0), {"xmin": fs.Dirichlet(0.0), "xmax": fs.Dirichlet(1.0)}, scheme="fo-ssph")


def sine(x):
    return np.sin(np.pi * x[:, 0])


def interrupted(steps, **kw):
    stopper = StopAfter(steps)
    with pytest.raises(KeyboardInterrupt):
        fs.Simulation(rod(), sine, **kw).run([0.01, 0.02, 0.05], [stopper])
    return stopper.saved


def read(state, implicit):
    model = rod()
    return validated_state(state, n=model.n, dim=model.dim, n_free=int(np.count_nonzero(model.free)),
                           implicit=implicit, max_steps=MAX_STEPS)


@pytest.mark.parametrize("kw,implicit", [(dict(dt=7e-4), False), (dict(integrator="bdf2", dt=7e-4), True),
                                         (dict(integrator="bdf2", rtol=1e-4), True)])
def test_entries_read_back_are_the_same_numbers(kw, implicit):
    saved = interrupted(20, **kw)
    again = read(saved, implicit).entries()
    assert sorted(again) == sorted(saved)
    for key, value in saved.items():
        assert np.array_equal(np.asarray(again[key]), np.asarray(value)), key
        assert type(again[key]) is type(value), key
    assert ("ladder" in saved) == (kw.get("dt") is None)  # adaptive runs save the controller's ladder


def test_segment_in_progress_and_between_outputs():
    run = read(interrupted(20, dt=7e-4), False)
    a, b, m, k = run.segment
    assert (a, b, m) == (0.01, 0.02, 15) and 0 < k < m  # ceil(0.01 / 7e-4) equal steps
    idle = RunState(0.5, np.zeros(3), 4, 0.1, None, np.ones(1), complex(-2.0, 0.0))
    assert idle.entries()["segment"].tolist() == [0.5, 0.5, 0.0, 0.0]
    assert "h_prev" not in idle.entries()  # explicit runs have no history


def test_an_older_implicit_checkpoint_without_history_starts_the_method_afresh():
    saved = interrupted(20, integrator="bdf2", dt=7e-4)
    for key in ("h_prev", "prev", "rejected"):
        del saved[key]
    hist = read(saved, True).history
    assert (hist.h_prev, hist.prev.size, hist.rejected, hist.ladder) == (0.0, 0, 0, None)


@pytest.mark.parametrize("edit,expected", [
    (lambda s: s.update(t=np.zeros(2)), "checkpoint entry 't': expected shape (), got (2,)"),
    (lambda s: s.update(lam=[1.0, np.inf]), "checkpoint entry 'lam': holds non-finite values"),
    (lambda s: s.update(k_assumed=np.zeros(1)), "checkpoint entry 'k_assumed': must be positive, got [0.0]"),
    (lambda s: s.update(segment=np.array([0.0, 1.0, 3.0, 4.0])),
     "checkpoint entry 'segment': not a valid step plan [0.0, 1.0, 3.0, 4.0]"),
    (lambda s: s.update(prev=np.zeros(0), h_prev=1e-3),
     "checkpoint entry 'prev' is missing (the step before the checkpoint)"),
    (lambda s: s.update(ladder=-1.0), "checkpoint entry 'ladder': must be >= 0, got -1.0"),
    (lambda s: s.update(T=np.zeros(20)), "checkpoint has 20 particles, the problem has 21"),
])
def test_a_bad_entry_is_named(edit, expected):
    saved = interrupted(20, integrator="bdf2", rtol=1e-4)
    edit(saved)
    with pytest.raises(fs.InputError) as err:
        read(saved, True)
    assert str(err.value) == expected
    with pytest.raises(fs.InputError) as err:  # the same refusal through Simulation.restore
        fs.Simulation(rod(), sine, integrator="bdf2", rtol=1e-4).restore(saved)
    assert str(err.value) == expected


def test_a_state_that_is_not_a_dictionary_is_refused():
    with pytest.raises(fs.InputError, match="checkpoint state must be a dictionary, got list"):
        read([("t", 0.0)], False)
