"""Scenario files: loading, overrides, hashing, and one-line errors with exit status 2."""
import textwrap

import pytest

from wcnav import cli, config

GOOD = textwrap.dedent("""
    name = "t"
    start = { x = 0.0, y = 0.0, theta = 0.0 }
    target = { x = 4.0, y = 0.0 }
    [[obstacles]]
    kind = "wall"
    start = [-1.0, 1.5]
    end = [6.0, 1.5]
""")


def run_cli(capsys, *argv):
    code = cli.main(list(argv))
    cap = capsys.readouterr()
    return code, cap.out, cap.err


# every shipped scenario and suite: tests/test_shipped.py (from the registries)


def test_overrides_change_the_value_and_the_hash():
    base = config.load_scenario("paper-fig3")
    sc = config.load_scenario("paper-fig3", {"agent.localization.particles": "200", "chair.errors.track_scale": 1.02})
    assert sc.agent.localization.particles == 200 and sc.chair.errors.track_scale == 1.02
    assert config.config_hash(sc) != config.config_hash(base)


def test_round_trip_through_toml_keeps_the_hash(tmp_path):
    sc = config.load_scenario("paper-fig5")
    p = tmp_path / "s.toml"
    p.write_text(config.to_toml(sc))
    assert config.config_hash(config.load_scenario(p)) == config.config_hash(sc)


BAD = {
    "syntax": ("name = \"t\"\ntarget = {x = 1", "TOML syntax error"),
    "unknown key": (GOOD + "\nspeed_of_light = 3\n", "speed_of_light: unknown key"),
    "wrong type": (GOOD.replace("x = 4.0", 'x = "far"'), "target.x"),
    "negative particles": (GOOD + "\n[agent.localization]\nparticles = -5\n", "agent.localization.particles"),
    "target in obstacle": (GOOD.replace("x = 4.0, y = 0.0", "x = 4.0, y = 1.5"), "inside an obstacle"),
    "period not a multiple": (GOOD + "\n[agent]\ncontrol_period = 0.0031\n", "whole multiple of physics.timestep"),
    "start on a wall": (GOOD.replace("start = [-1.0, 1.5]", "start = [-1.0, 0.2]").replace("end = [6.0, 1.5]", "end = [6.0, 0.2]"),
                        "overlaps an obstacle"),
    # was an internal error when the particle filter was built (23 Dec 2026)
    "free space beyond the footprint": (GOOD + "\n[agent.localization]\nfree_space = 0.5\n",
                                        "agent.localization.free_space: 0.5 m would shrink"),
    # the settings of 24 Dec 2026
    "soft edge too wide": (GOOD + "\n[agent.localization.beam]\nedge_blur = 0.7\n",
                           "agent.localization.beam.edge_blur"),
    "motion gate negative": (GOOD + "\n[agent.localization]\nupdate_min = [-0.2, 0.5]\n",
                             "agent.localization.update_min"),
    "agreement above one": (GOOD + "\n[agent.safety]\nagreement = 1.5\n", "agent.safety.agreement"),
    "lane corridor zero": (GOOD + "\n[agent.lane]\nenabled = true\ncorridor = 0\n", "agent.lane.corridor"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_is_one_line_and_exit_2(tmp_path, capsys, case):
    text, expected = BAD[case]
    p = tmp_path / "bad.toml"
    p.write_text(text)
    code, out, err = run_cli(capsys, "check", str(p))
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(p) in err and expected in err


def test_missing_file_and_unknown_name(tmp_path, capsys):
    code, _, err = run_cli(capsys, "check", str(tmp_path / "nope.toml"))
    assert code == 2 and "no such file" in err and err.count("\n") == 1
    code, _, err = run_cli(capsys, "run", "no-such-scenario", "--engine", "kinematic")
    assert code == 2 and "no such scenario" in err and "paper-fig5" in err


def test_bad_set_override_is_exit_2(capsys, tmp_path):
    code, _, err = run_cli(capsys, "run", "paper-fig3", "--engine", "kinematic", "--out", str(tmp_path),
                           "--set", "agent.localization.particles=-1")
    assert code == 2 and "agent.localization.particles" in err
    code, _, err = run_cli(capsys, "run", "paper-fig3", "--engine", "kinematic", "--set", "novalue")
    assert code == 2 and "KEY=VALUE" in err


def test_bad_log_particles_is_exit_2(capsys, tmp_path):
    code, _, err = run_cli(capsys, "run", "paper-fig3", "--engine", "kinematic", "--out", str(tmp_path),
                           "--log-particles", "some")
    assert code == 2 and "--log-particles" in err and err.count("\n") == 1
    import wcnav
    with pytest.raises(config.ConfigError, match="log_particles"):
        wcnav.run("paper-fig3", engine="kinematic", out=tmp_path, log_particles="some")


def test_unknown_engine_is_exit_2(capsys):
    code, _, err = run_cli(capsys, "run", "paper-fig3", "--engine", "warp")
    assert code == 2 and "engine" in err


def test_an_output_folder_that_cannot_be_made_is_exit_2(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    code, _, err = run_cli(capsys, "run", "paper-fig3", "--engine", "kinematic", "--out", str(blocker / "out"))
    assert code == 2 and str(blocker / "out") in err and "output folder" in err and err.count("\n") == 1
