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


def test_compiled_scalar_path_is_the_python_one_to_the_bit():
    """fuzzy._infer_one (the control loop's compiled inference) against infer_one's Python
    reference with ``==``, on the shipped rule base and random ones (triangles and trapezoids,
    shoulders at infinity, degenerate flanks), at random inputs and at every term's corners.
    Caught (each planted once): the rise's test x < b as x <= b (a vertical flank's corner); the
    rules' weights mu_d * mu_phi as mu_d + mu_phi."""
    from wcnav.agent import fuzzy
    rng = np.random.default_rng(3)

    def random_base(k):
        def term():
            p = np.sort(rng.uniform(-4.0, 4.0, 4 if rng.random() < 0.5 else 3))
            if rng.random() < 0.3:
                p[1] = p[0]                                # a vertical rising flank
            if rng.random() < 0.2:
                p[0] = -np.inf
            if rng.random() < 0.2:
                p[-1] = np.inf
            return ("trapezoid" if len(p) == 4 else "triangle"), tuple(float(v) for v in p)
        dt = {f"d{i}": term() for i in range(int(rng.integers(1, 5)))}
        pt = {f"p{i}": term() for i in range(int(rng.integers(1, 6)))}
        rules = [(a, b, float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1))) for a in dt for b in pt
                 if rng.random() < 0.8]
        return RuleBase(dt, pt, rules, f"random {k}", "")

    bases = [RuleBase.load()] + [random_base(k) for k in range(60)]
    checked = 0
    for rb in bases:
        f = FuzzyController(rb)
        corners = [v for _, pts in [*rb.d_terms.values(), *rb.phi_terms.values()] for v in pts if math.isfinite(v)]
        xs = [*rng.uniform(-5.0, 5.0, 200), *corners, *np.nextafter(corners, np.inf), *np.nextafter(corners, -np.inf)]
        for x in xs:
            for y in (x, *rng.uniform(-5.0, 5.0, 3)):
                fuzzy.COMPILED = False
                try:
                    want = f.infer_one(float(x), float(y))
                finally:
                    fuzzy.COMPILED = True
                got = f.infer_one(float(x), float(y))
                assert got == want and [math.copysign(1.0, v) for v in got] == [math.copysign(1.0, v) for v in want]
                checked += 1
    assert checked > 40000
