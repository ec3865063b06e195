"""A log is data (docs/agents.md, "Code runs only where you asked"): replaying or rendering a log
from someone else imports no ``module:factory`` agent its scenario names unless the user asks
(``--set agent.kind=...``, ``--trust-log``), and ``wcnav render`` feeds none of its model
attachments to MuJoCo's parsers (it renders the model rebuilt from the validated scenario)."""
from __future__ import annotations

import json
import sys
import textwrap

import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

import wcnav
from wcnav import cli
from wcnav import logs as L

EVIL = "evil_module:factory"


def _evil(tmp_path, monkeypatch):
    """An importable ``evil_module`` whose import writes a marker file; returns the marker."""
    marker = tmp_path / "IMPORTED"
    lib = tmp_path / "lib"
    lib.mkdir(exist_ok=True)
    (lib / "evil_module.py").write_text(textwrap.dedent(f"""\
        import pathlib
        import numpy as np
        pathlib.Path({str(marker)!r}).write_text("evil_module was imported")

        class Forward:
            def reset(self):
                pass
            def __call__(self, timestep):
                return np.array([1.0, 1.0])

        def factory(spec, seed):
            return Forward()
        """))
    monkeypatch.syspath_prepend(str(lib))
    return marker


def _forget(marker):
    marker.unlink(missing_ok=True)
    sys.modules.pop("evil_module", None)


def _rewrite(src, dst, attachments, messages=None):
    """A copy of the MCAP ``src`` at ``dst`` with the named attachments' data replaced (and each
    message's data passed through ``messages(topic, data)`` if given)."""
    with open(src, "rb") as f, open(dst, "wb") as g:
        r = make_reader(f)
        w = Writer(g)
        w.start(profile="", library="crafted")
        for m in r.iter_metadata():
            w.add_metadata(m.name, m.metadata)
        for a in r.iter_attachments():
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, attachments.get(a.name, a.data))
        schemas, channels = {}, {}
        for schema, channel, msg in r.iter_messages(log_time_order=False):
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                          schemas[schema.id], dict(channel.metadata))
            data = msg.data if messages is None else messages(channel.topic, msg.data)
            w.add_message(channels[channel.id], msg.log_time, data, msg.publish_time, msg.sequence)
        w.finish()
    return dst


@pytest.fixture(scope="module")
def evil_log(tmp_path_factory):
    """A physics log whose scenario names ``evil_module:factory`` (run once, the marker removed)."""
    tmp = tmp_path_factory.mktemp("evil")
    mp = pytest.MonkeyPatch()
    try:
        marker = _evil(tmp, mp)
        wcnav.run("paper-fig3", engine="physics", out=tmp / "run", plot=False,
                  overrides={"agent.kind": EVIL, "time_limit": 0.5})
        assert marker.exists()                      # the run imported it: the user asked for it
        _forget(marker)
        yield tmp / "run" / "run.mcap", marker
    finally:
        mp.undo()
        sys.modules.pop("evil_module", None)


def test_replay_of_a_log_naming_a_module_factory_imports_nothing_and_says_how(evil_log, monkeypatch, capsys):
    log, marker = evil_log
    _evil(marker.parent, monkeypatch)               # importable, so an import would leave the marker
    _forget(marker)
    assert cli.main(["replay", str(log)]) == 2
    err = capsys.readouterr().err
    assert not marker.exists()
    assert err.count("\n") == 1 and EVIL in err and "--trust-log" in err and f"--set agent.kind={EVIL}" in err
    # another agent asked for on the command line: a what-if, still nothing of the log imported
    assert cli.main(["replay", str(log), "--set", "agent.kind=paper", "--out", str(marker.parent / "w")]) == 0
    assert not marker.exists()
    # the user asks: then it is imported, and the replay is exact
    assert cli.main(["replay", str(log), "--trust-log"]) == 0
    assert marker.exists() and "identical" in capsys.readouterr().out
    _forget(marker)
    assert cli.main(["replay", str(log), "--set", f"agent.kind={EVIL}", "--out", str(marker.parent / "w2")]) == 0
    assert marker.exists()
    _forget(marker)


def _render(log, out, capsys):
    code = cli.main(["render", str(log), "--out", str(out)])
    return code, capsys.readouterr()


def _frames(out) -> int:
    try:
        import imageio_ffmpeg
    except ImportError:
        return len(list(out.parent.glob(out.stem + "_frames/*.png")))
    return sum(1 for _ in imageio_ffmpeg.read_frames(str(out))) - 1


def test_render_imports_no_agent_and_renders_the_rebuilt_model(evil_log, monkeypatch, capsys):
    log, marker = evil_log
    _evil(marker.parent, monkeypatch)
    _forget(marker)
    out = marker.parent / "v.mp4"
    code, cap = _render(log, out, capsys)
    assert code in (0, 2) and not marker.exists()
    assert "differs" not in cap.err                 # the logged MJB is exactly the rebuilt model's
    assert _frames(out) == 6


@pytest.mark.parametrize("what", ["garbage", "another model"])
def test_render_of_a_crafted_mjb_renders_the_rebuilt_model_and_says_so(what, evil_log, tmp_path, capsys):
    import mujoco
    import numpy as np
    log, _ = evil_log
    if what == "garbage":
        mjb = b"\x00MJB" + bytes(range(256)) * 64
    else:                   # a valid MJB of a model without a chair: loading it could not render the log
        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom type='sphere' size='1'/></worldbody></mujoco>")
        buf = np.empty(mujoco.mj_sizeModel(m), np.uint8)
        mujoco.mj_saveModel(m, None, buf)
        mjb = buf.tobytes()
    crafted = _rewrite(log, tmp_path / "crafted.mcap",
                       {L.MJB_ATTACHMENT: mjb, L.MJCF_ATTACHMENT: b"<mujoco><include file='/etc/passwd'/></mujoco>"})
    out = tmp_path / "v.mp4"
    code, cap = _render(crafted, out, capsys)
    assert code in (0, 2), cap.err
    note = [ln for ln in cap.err.splitlines() if "model.mjb" in ln]
    assert len(note) == 1 and "differs from the rebuilt model" in note[0] and "scenario.toml" in note[0]
    assert _frames(out) == 6


def test_render_refuses_states_that_do_not_fit_the_rebuilt_model(evil_log, tmp_path, capsys):
    log, _ = evil_log

    def short_qpos(topic, data):
        if topic != L.PHYSICS_STATE:
            return data
        st = json.loads(data)
        return json.dumps({**st, "qpos": st["qpos"][:-1]}).encode()

    crafted = _rewrite(log, tmp_path / "c1.mcap", {}, short_qpos)
    code, cap = _render(crafted, tmp_path / "v1.mp4", capsys)
    assert code == 2 and cap.err.count("\n") == 1 and "does not fit the model rebuilt" in cap.err, cap.err
    # a corrupt scenario attachment: bad input, one line, nothing rendered
    crafted = _rewrite(log, tmp_path / "c2.mcap", {L.SCENARIO_ATTACHMENT: b"chair = 7\n"})
    code, cap = _render(crafted, tmp_path / "v2.mp4", capsys)
    assert code == 2 and cap.err.count("\n") == 1 and "scenario.toml" in cap.err, cap.err
    assert not (tmp_path / "v2.mp4").exists()
