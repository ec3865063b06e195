"""The go-to-goal controller against simpful's Sugeno inference (an independent implementation)."""
import math

import numpy as np
import pytest
import simpful as sf

from wcnav.agent.fuzzy import FuzzyController, RuleBase

BIG = 1e6


def simpful_system(rb: RuleBase):
    fs = sf.FuzzySystem(operators=["AND_PRODUCT"], show_banner=False)

    def fset(name, shape, pts):
        pts = [max(min(p, BIG), -BIG) for p in pts]
        if shape == "triangle":
            return sf.FuzzySet(function=sf.Triangular_MF(*pts), term=name)
        return sf.FuzzySet(function=sf.Trapezoidal_MF(*pts), term=name)

    fs.add_linguistic_variable("d", sf.LinguisticVariable([fset(n, *t) for n, t in rb.d_terms.items()],
                                                          universe_of_discourse=[0, 50]))
    fs.add_linguistic_variable("phi", sf.LinguisticVariable([fset(n, *t) for n, t in rb.phi_terms.items()],
                                                            universe_of_discourse=[-math.pi, math.pi]))
    rules = []
    for i, (dn, pn, vl, vr) in enumerate(rb.rules):
        fs.set_crisp_output_value(f"vl{i}", vl)
        fs.set_crisp_output_value(f"vr{i}", vr)
        rules += [f"IF (d IS {dn}) AND (phi IS {pn}) THEN (VL IS vl{i})",
                  f"IF (d IS {dn}) AND (phi IS {pn}) THEN (VR IS vr{i})"]
    fs.add_rules(rules)
    return fs


def test_equals_simpful_on_a_dense_grid():
    rb = RuleBase.load()
    ours = FuzzyController(rb)
    fs = simpful_system(rb)
    ds = np.linspace(0.0, 6.0, 25)
    phis = np.linspace(-math.pi + 1e-6, math.pi, 31)
    got = ours.infer(ds[:, None], phis[None, :])
    for i, d in enumerate(ds):
        for j, phi in enumerate(phis):
            fs.set_variable("d", d)
            fs.set_variable("phi", phi)
            out = fs.Sugeno_inference(["VL", "VR"], ignore_warnings=True)
            assert got[i, j, 0] == pytest.approx(out["VL"], abs=1e-9)
            assert got[i, j, 1] == pytest.approx(out["VR"], abs=1e-9)


def test_mirror_symmetry_swaps_the_wheels():
    f = FuzzyController(RuleBase.load())
    d = np.linspace(0, 6, 40)[:, None]
    phi = np.linspace(-3, 3, 41)[None, :]
    a, b = f.infer(d, phi), f.infer(d, -phi)
    np.testing.assert_allclose(a[..., 0], b[..., 1], atol=1e-12)
    np.testing.assert_allclose(a[..., 1], b[..., 0], atol=1e-12)


def test_zero_at_the_target_and_turns_towards_it():
    f = FuzzyController(RuleBase.load())
    assert np.allclose(f.infer(0.0, np.linspace(-3, 3, 13)), 0.0)
    vl, vr, d, phi = f((0.0, 0.0, 0.0), (2.0, 2.0))      # target to the left
    assert phi > 0 and vr > vl and vr + vl > 0
    vl, vr = f.infer(5.0, 0.0)
    assert vl == vr > 0


def test_scalar_path_equals_the_vectorized_one():
    f = FuzzyController(RuleBase.load())
    for d in np.linspace(0, 6, 23):
        for phi in np.linspace(-3.1, 3.1, 29):
            assert f.infer_one(d, phi) == pytest.approx(tuple(f.infer(d, phi)), abs=1e-12)
