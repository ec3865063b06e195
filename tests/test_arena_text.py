"""The arena's MJCF text with the chair's part made once per process (``arena.xml``) is the text of
``arena.build`` (the reference: the whole model through PyMJCF), and the two compile to the same
MjModel: every array and the binary model file (``mj_saveModel``) equal, over scenarios and seeds
that change each thing the chair's part depends on (people, terrain and disturbances included).

Planted and seen failing: the chair's cache key without the sensors (a chair with another sonar
height reused); the frame left at the template's origin; the root default's line kept twice."""
import mujoco
import numpy as np
import pytest

from wcnav.config import load_scenario
from wcnav.world import arena

DISTURBED = {"physics.disturbances.roughness_height": 0.003, "physics.disturbances.random_patches": 4,
             "physics.disturbances.occupant_mass_std": 10.0,
             "physics.disturbances.occupant_com_std": [0.03, 0.03, 0.03]}
CASES = [          # (scenario, seed, overrides): consecutive cases share a chair where they can
    ("clutter", 101, {}), ("clutter", 102, {}), ("clutter", 103, {}),
    ("clutter", 104, {"sensors.height": 0.42}),                        # only the sonar changes
    ("clutter", 105, {"chair.errors.left_radius_scale": 1.02}),        # only the chair's true radii
    ("clutter", 106, {"physics.timestep": 0.001}),                     # only the header's timestep
    ("clutter", 107, {"physics.disturbances.occupant_mass": 120.0}),  # only the occupant (no draw)
    ("paper-fig5", 0, {}), ("paper-fig5", 1, {}),
    ("paper-fig5", 0, DISTURBED), ("paper-fig5", 1, DISTURBED),        # the occupant's spread draws from the seed
    ("hallway-people", 0, {}), ("crowd", 3, {}), ("crossing", 1, {}),
    ("hallway-terrain", 0, {}), ("doorways", 2, {}), ("hallway", 0, {}),
]


def _mjb(model: mujoco.MjModel) -> bytes:
    buf = np.empty(mujoco.mj_sizeModel(model), np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return buf.tobytes()


def _arrays(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {k: v for k in dir(model) if not k.startswith("_") and isinstance(v := getattr(model, k), np.ndarray)}


@pytest.fixture(scope="module")
def texts():
    arena._CHAIRS.clear()
    out = []
    for name, seed, over in CASES:
        sc = load_scenario(name, over, seed=seed)
        reference = arena.build(sc, seed=seed)
        assert arena._splice(sc, seed) is not None, f"{name} {seed}: the reference, not the splice"
        reference_text = (reference.to_xml_string(), reference.get_assets())
        out.append(((name, seed, tuple(over)), arena.xml(sc, seed), reference_text))
    return out


def test_the_spliced_text_is_the_references_bytes(texts):
    for case, (text, assets), (ref_text, ref_assets) in texts:
        assert text == ref_text, case
        assert assets.keys() == ref_assets.keys() and all(assets[k] == ref_assets[k] for k in assets), case


def test_the_spliced_text_compiles_to_the_same_model(texts):
    for case, (text, assets), (ref_text, ref_assets) in texts:
        mine = mujoco.MjModel.from_xml_string(text, assets)
        ref = mujoco.MjModel.from_xml_string(ref_text, ref_assets)
        a, b = _arrays(mine), _arrays(ref)
        assert a.keys() == b.keys() and len(a) > 100, case
        for k in a:
            assert a[k].dtype == b[k].dtype and a[k].shape == b[k].shape and a[k].tobytes() == b[k].tobytes(), (case, k)
        assert _mjb(mine) == _mjb(ref), case


def test_the_chair_is_made_once_for_a_suites_rooms():
    """Seeds of one family (other rooms, one chair) make one chair; another sonar layout a second."""
    arena._CHAIRS.clear()
    for seed in (201, 202, 203):
        arena.xml(load_scenario("clutter", seed=seed), seed)
    assert len(arena._CHAIRS) == 1
    arena.xml(load_scenario("clutter", {"sensors.height": 0.42}, seed=204), 204)
    assert len(arena._CHAIRS) == 2
