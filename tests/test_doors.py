"""Every input through one door (issue 31): files of every kind refused unless regular, whichever argument or field
names them; a design for another arm refused wherever it meets a scenario; errors that keep their meaning across
Dask; one rule for massless bodies; degenerate premise regions, out-of-range JSON numbers, broadcasting and locked
joints; local clusters without a dashboard; the recursive engine as a URDF's default."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import signal
import socket
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from exo_design.cli import _parser, main
from exo_design.errors import ComputationError, ConfigError, NotHurwitzError, SimulationError

HANG = 60  # s: a guard against a hang (a FIFO opened for reading), not a timing assertion
SECOND = REPO / "exo_design" / "data" / "arms" / "second_arm.urdf"

# Every argument of every command, by what it names: an input file, an output, or no file. A new argument fails
# test_every_argument_is_classified until it is put here, so no input can bypass the door untested.
OUTPUTS = {("parameters", "json"), ("links export", "urdf"), ("certify", "json"), ("export", "out"),
           ("noise", "out"), ("simulate", "out"), ("plot", "out"), ("claims", "json"), ("campaign", "out"),
           ("check", "json"), ("tune", "out"), ("audit", "json"), ("audit", "markdown"), ("tables", "out"), ("patient", "json")}
NOT_FILES = {("patient", "body_mass"), ("patient", "stature"), ("patient", "sex"), ("patient", "table"),
             ("parameters", "which"), ("model", "form"), ("model", "tip"), ("model", "lock"), ("model", "q"),
             ("model", "qd"), ("model", "engine"), ("links export", "tip"), ("links export", "lock"),
             ("links export", "body_mass"), ("links export", "stature"), ("links export", "sex"),
             ("schema", "kind"), ("certify", "set"), ("export", "sample_rate"), ("export", "u_max"),
             ("export", "saturate_estimates"), ("export", "set"), ("noise", "points"), ("noise", "set"),
             ("simulate", "set"), ("simulate", "quiet"), ("campaign", "scheduler"), ("campaign", "workers"),
             ("campaign", "set"), ("campaign", "quiet"), ("check", "runs"), ("check", "seed"),
             ("check", "scheduler"), ("check", "workers"), ("check", "quiet"), ("tune", "scheduler"),
             ("tune", "workers"), ("tune", "set"), ("tune", "quiet"), ("audit", "tip"), ("audit", "lock"),
             ("tables", "grid")}  # fmt: skip


def _inputs(bad: dict[str, Path], out: Path) -> dict[tuple[str, str], list[str]]:
    """(command, argument) -> a command line whose only bad part is that argument, naming ``bad[suffix]``."""
    return {
        ("parameters", "file"): ["parameters", "--file", str(bad["toml"])],
        ("model", "links"): ["model", "links", "--links", str(bad["urdf"])],
        ("model", "params"): ["model", "full", "--params", str(bad["toml"])],
        ("links export", "file"): ["links", "export", str(bad["urdf"]), "--urdf", str(out / "x.urdf")],
        ("certify", "design"): ["certify", str(bad["toml"])],
        ("export", "design"): ["export", str(bad["toml"]), "--out", str(out / "c")],
        ("noise", "design"): ["noise", str(bad["toml"]), "--out", str(out / "n")],
        ("noise", "scenario"): ["noise", "paper", "--scenario", str(bad["toml"]), "--out", str(out / "n")],
        ("verify", "certificate"): ["verify", str(bad["json"])],
        ("simulate", "scenario"): ["simulate", str(bad["toml"]), "--quiet"],
        ("simulate", "design"): ["simulate", "paper", "--design", str(bad["toml"]), "--quiet"],
        ("plot", "result"): ["plot", str(bad["nc"]), "--out", str(out / "p")],
        ("campaign", "campaign"): ["campaign", str(bad["toml"]), "--out", str(out / "k")],
        ("check", "requirements"): ["check", str(bad["toml"]), "paper", "--workers", "0"],
        ("check", "design"): ["check", "clinical", str(bad["toml"]), "--workers", "0"],
        ("tune", "requirements"): ["tune", str(bad["toml"]), "--out", str(out / "t"), "--workers", "0"],
        ("audit", "links"): ["audit", "--links", str(bad["urdf"])],
    }


def _set_keys(bad: dict[str, Path], out: Path) -> dict[str, list[str]]:
    """The ``--set`` keys (and fields) that name files, each given the bad file."""
    return {
        "scenario plant.links": ["simulate", "paper", "--quiet", "--set", 'plant.form="links"',
                                 "--set", f'plant.links="{bad["urdf"]}"'],
        "scenario controller.links": ["simulate", "second-arm", "--quiet", "--set", f'controller.links="{bad["urdf"]}"'],
        "scenario plant.file": ["simulate", "paper", "--quiet", "--set", f'plant.file="{bad["toml"]}"'],
        "scenario design": ["simulate", "paper", "--quiet", "--set", f'design="{bad["toml"]}"'],
        "design arm.links": ["certify", "paper", "--set", f'arm.links="{bad["urdf"]}"'],
        "campaign scenario": ["campaign", "paper-tolerances", "--out", str(out / "k2"), "--workers", "0",
                              "--set", f'scenario="{bad["toml"]}"'],
        "requirements design.base": ["tune", "clinical", "--out", str(out / "t2"), "--workers", "0",
                                     "--set", f'design.base="{bad["toml"]}"'],
        "noise --set plant.links": ["noise", "paper", "--out", str(out / "n2"), "--set", 'plant.form="links"',
                                    "--set", f'plant.links="{bad["urdf"]}"'],
    }  # fmt: skip


def _walk(parser: argparse.ArgumentParser, prefix: str = ""):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, f"{prefix} {name}".strip())
        elif not isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
            yield prefix, action.dest


def test_every_argument_is_classified():
    inputs = set(_inputs({k: Path("x") for k in ("toml", "urdf", "json", "nc")}, Path("o")))
    found = set(_walk(_parser()))
    assert found == inputs | OUTPUTS | NOT_FILES, (found - inputs - OUTPUTS - NOT_FILES, (inputs | OUTPUTS | NOT_FILES) - found)


@contextlib.contextmanager
def _guard(seconds: int = HANG):
    """Fail instead of hanging (SIGALRM interrupts a blocked open or read)."""

    def alarm(signum, frame):
        raise TimeoutError(f"no answer within {seconds} s: the command hung")

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _main(argv: list[str]) -> tuple[int, str]:
    """The command line in this process (as a user runs it), its exit code and standard error."""
    err = io.StringIO()
    with _guard(), warnings.catch_warnings(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    return code, err.getvalue()


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """For each kind of non-regular file, one path per suffix the commands read: a FIFO, the zero device, a
    directory."""
    root = tmp_path_factory.mktemp("doors")
    kinds = {}
    for kind in ("fifo", "device", "directory"):
        d = root / kind
        d.mkdir()
        paths = {}
        for suffix in ("toml", "urdf", "json", "nc"):
            p = d / f"bad.{suffix}"
            if kind == "fifo":
                os.mkfifo(p)
            elif kind == "device":
                p.symlink_to("/dev/zero")
            else:
                p.mkdir()
            paths[suffix] = p
        kinds[kind] = paths
    return root, kinds


WORDS = {"fifo": "FIFO", "device": "character device", "directory": "directory"}


@pytest.mark.parametrize("kind", ["fifo", "device", "directory"])
def test_every_input_argument_refuses_what_is_not_a_regular_file(hostile, kind, tmp_path):
    """A FIFO (which would hang a reader), the zero device (which would fill memory) and a directory, given to every
    input argument of every command: exit 2, one line naming the file and what it is."""
    _, kinds = hostile
    bad = kinds[kind]
    for (command, dest), argv in _inputs(bad, tmp_path).items():
        code, err = _main(argv)
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1, (command, dest, code, err)
        named = [p for p in bad.values() if str(p) in err]
        assert named and ("not a regular file" in err or "is a directory" in err), (command, dest, err)
        assert WORDS[kind] in err or "not a regular file" in err, (command, dest, err)


@pytest.mark.parametrize("kind", ["fifo", "device"])
def test_every_field_that_names_a_file_goes_through_the_door(hostile, kind, tmp_path):
    _, kinds = hostile
    bad = kinds[kind]
    for what, argv in _set_keys(bad, tmp_path).items():
        code, err = _main(argv)
        assert code == 2 and len(err.strip().splitlines()) == 1, (what, code, err)
        assert WORDS[kind] in err and any(str(p) in err for p in bad.values()), (what, err)


def test_the_door_reads_regular_files_and_caps_their_size(tmp_path):
    from exo_design.io import INPUT_LIMITS, read_input_file

    p = tmp_path / "ok.toml"
    p.write_bytes(b"x = 1\n")
    assert read_input_file(p) == b"x = 1\n"
    link = tmp_path / "link.toml"
    link.symlink_to(p)  # a link to a regular file is a regular file
    assert read_input_file(link) == b"x = 1\n"
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(INPUT_LIMITS["text"] + 1)  # sparse: refused by its size, never read
    with pytest.raises(ConfigError, match="more than the") as exc:
        read_input_file(big)
    assert exc.value.file == str(big)
    with pytest.raises(ConfigError, match="no such file"):
        read_input_file(tmp_path / "missing.toml")


# --- the arm, wherever a design meets a scenario ----------------------------------------------------------------------
def _three_joint_design(tmp_path: Path) -> Path:
    text = (REPO / "exo_design" / "data" / "designs" / "paper.toml").read_text()
    p = tmp_path / "three.toml"
    p.write_text(text + "\n[arm]\njoints = 3\n")
    return p


def test_simulate_clinical_with_the_second_arm_design_is_refused_naming_both():
    code, err = _main(["simulate", "clinical", "--design", "second-arm", "--quiet"])
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "second-arm" in err and "7 joints" in err and "AKB" in err and "5 joints" in err


@pytest.mark.parametrize("argv, design, arm", [
    (["simulate", "second-arm", "--design", "paper", "--quiet"], "'paper'", "second_arm.urdf"),
    (["noise", "second-arm", "--scenario", "device", "--out", "{tmp}/n"], "'second-arm'", "AKB"),
    (["simulate", "clinical", "--design", "{three}", "--quiet"], "3 joints", "AKB"),
    (["check", "clinical", "second-arm", "--runs", "2"], "'second-arm'", "AKB"),  # on the default cluster
    (["tune", "clinical", "--out", "{tmp}/t", "--set", 'design.base="second-arm"'], "'second-arm'", "AKB"),
])  # fmt: skip
def test_a_design_for_another_arm_is_refused_on_every_path(argv, design, arm, tmp_path):
    three = _three_joint_design(tmp_path)
    argv = [a.format(tmp=tmp_path, three=three) for a in argv]
    code, err = _main(argv)
    assert code == 2 and len(err.strip().splitlines()) == 1, (argv, err)
    assert design in err and arm in err, (argv, err)


def test_a_design_for_another_arm_of_as_many_joints_is_refused(tmp_path):
    """Same number of joints, another arm (compared by every number of its chain): refused, naming both."""
    from exo_design.design.spec import load_design
    from exo_design.sim.scenario import check_design_arm, load_scenario

    other = tmp_path / "other.urdf"
    other.write_text(SECOND.read_text().replace('<mass value="2.2"/>', '<mass value="2.3"/>', 1))
    design = load_design("second-arm", [f'arm.links="{other}"'])
    sc = load_scenario("second-arm")
    with pytest.raises(ConfigError, match="another arm") as exc:
        check_design_arm(design, n=sc.n, arm=sc.plant_arm, scenario=sc.source)
    assert "other.urdf" in str(exc.value) and "second_arm.urdf" in str(exc.value)
    check_design_arm(load_design("second-arm"), n=sc.n, arm=sc.plant_arm, scenario=sc.source)  # its own arm: fine


# --- errors across Dask ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("error", [
    ConfigError("expected a number", file="d.toml", key="gains.k1"),
    NotHurwitzError("not Hurwitz", key="gains"),
    ComputationError("the solver did not converge"),
    SimulationError("blew up", time=1.25, state=[0.1] * 20),
])  # fmt: skip
def test_errors_keep_their_kind_and_fields_across_a_worker_boundary(error):
    import pickle

    back = pickle.loads(pickle.dumps(error))  # what Dask does with a task's exception
    assert type(back) is type(error) and str(back) == str(error) and back.exit_code == error.exit_code
    for attr in ("file", "key", "time", "state"):
        assert getattr(back, attr, None) == getattr(error, attr, None)


def _load_design_on_a_worker(name: str):
    from exo_design.design.spec import load_design

    return load_design(name)


def test_a_config_error_raised_on_a_worker_reaches_the_client_as_itself():
    from exo_design.campaign import dask_client

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with dask_client(scheduler=None, workers=1) as client:
            with pytest.raises(ConfigError) as exc:
                client.submit(_load_design_on_a_worker, "no-such-design.toml").result()
    assert exc.value.file == "no-such-design.toml" and exc.value.exit_code == 2


# --- massless bodies, one rule -------------------------------------------------------------------------------------
def _with_child(inertial: str) -> str:
    """The second arm with a body on a fixed joint under its last link."""
    text = SECOND.read_text()
    last = "hand"
    assert f'<link name="{last}">' in text, "the second arm's last link"
    body = (f'  <link name="pad">{inertial}</link>\n'
            f'  <joint name="pad_mount" type="fixed"><parent link="{last}"/><child link="pad"/>'
            '<origin xyz="0.05 0 0.02" rpy="0 0 0"/></joint>\n')
    return text.replace("</robot>", body + "</robot>")


def test_a_massless_body_with_an_inertia_has_dynamics_as_in_pinocchio(tmp_path):
    import pinocchio as pin

    from exo_design.model.core import build_model
    from exo_design.model.urdf import read_urdf

    path = tmp_path / "pad.urdf"
    path.write_text(_with_child('<inertial><mass value="0"/><inertia ixx="0.02" iyy="0.03" izz="0.04" ixy="0" '
                                'iyz="0" ixz="0"/></inertial>'))
    chain = read_urdf(path)
    notes = " ".join(chain.findings())
    assert "link 'pad': no mass but a rotational inertia" in notes
    assert "no dynamics): imu" in notes and "imu, pad" not in notes  # a frame is one of no mass and no inertia
    plain = build_model("links", links=SECOND, engine="recursive")
    loaded = build_model("links", links=chain, engine="recursive")
    model = pin.buildModelFromUrdf(str(path))
    model.armature = np.array([float(chain.bodies[i].motor_inertia * chain.bodies[i].gear_ratio**2)
                               for i in chain.moving])  # the reflected rotor inertias URDF has no element for
    data = model.createData()
    q = np.array([0.3, -0.2, 0.05, 0.4, 0.1, -0.3, 0.2])
    from conftest import pin_configuration

    M_pin = pin.crba(model, data, pin_configuration(model, q))
    M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
    assert np.abs(loaded.inertia(q) - M_pin).max() < 1e-10  # the note and the dynamics agree, with Pinocchio
    assert np.abs(loaded.inertia(q) - plain.inertia(q)).max() > 1e-3  # and the inertia is there


def test_a_frame_with_neither_mass_nor_inertia_is_a_frame(tmp_path):
    from exo_design.model.urdf import read_urdf

    path = tmp_path / "frame.urdf"
    path.write_text(_with_child(""))
    assert "frames off the chain (no mass and no inertia: no dynamics): imu, pad" in " ".join(read_urdf(path).findings())


@pytest.mark.parametrize("inertial, what", [
    ('<inertial><mass value="0"/><inertia ixx="-0.02" iyy="0.03" izz="0.04" ixy="0" iyz="0" ixz="0"/></inertial>',
     "not positive semidefinite"),
    ('<inertial><mass value="0.5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0.05" iyz="0" ixz="0"/></inertial>',
     "not positive semidefinite"),
])  # fmt: skip
def test_an_inertia_that_cannot_be_physical_is_refused_wherever_it_sits(inertial, what, tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(_with_child(inertial))
    code, err = _main(["model", "links", "--links", str(path)])
    assert code == 2 and what in err and "pad" in err, err


# --- degenerate regions, JSON numbers, broadcasting, locks ------------------------------------------------------------
@pytest.mark.parametrize("q_min, q_max", [
    ([0.1, 0.2, 0.3, 0.4, 0.5], [0.1, 0.2, 0.3, 0.4, 0.5]),  # no joint varies
    ([0.1, 0.2, 0.3, 0.4, -1.0], [0.1, 0.2, 0.3, 0.4, 1.0]),  # only joint 5, which M, G do not depend on in "paper"
])  # fmt: skip
def test_a_degenerate_region_is_bounded_and_no_looser_than_a_box_around_it(q_min, q_max):
    import dataclasses

    from exo_design.design.premises import derive_premises, parse_premises

    _, region, pset = parse_premises({"kind": "derived", "conditions": "clinical"}, source="t", n=5, rho=(0.6, 1.0))
    thin = dataclasses.replace(region, q_min=tuple(q_min), q_max=tuple(q_max))
    wide = dataclasses.replace(region, q_min=tuple(a - 0.05 for a in q_min), q_max=tuple(b + 0.05 for b in q_max))
    d, w = derive_premises(thin, pset, nodes=64), derive_premises(wide, pset, nodes=4000)
    assert all(np.isfinite([d.c, d.v, d.gamma])) and d.c > 0 and d.v > 0
    # the thin box lies inside the wide one, and its bounds are sound: they can be no larger than the wide box's
    assert d.c <= w.c * (1 + 1e-9) and d.v <= w.v * (1 + 1e-9) and d.gamma <= w.gamma * (1 + 1e-9)


def test_certify_of_a_degenerate_region_gives_a_verdict_not_an_internal_error():
    code, err = _main(["certify", "paper", "--set", 'premises.kind="derived"', "--set", 'premises.conditions="clinical"',
                       "--set", "premises.q_min=[0.1,0.2,0.3,0.4,0.5]", "--set", "premises.q_max=[0.1,0.2,0.3,0.4,0.5]"])
    assert code in (0, 1), err


def test_a_json_integer_beyond_float_range_is_refused_in_one_line(tmp_path):
    out = tmp_path / "cert.json"
    code, err = _main(["certify", "paper", "--json", str(out)])
    assert code == 0, err
    cert = json.loads(out.read_text())
    cert["design"]["switching"]["eps0"] = 10**400  # written out in digits: JSON has no limit, a float has
    code, err = _verify_text(json.dumps(cert))
    assert code == 2 and "beyond the range of a float" in err and len(err.strip().splitlines()) == 1, err


def _verify_text(text: str) -> tuple[int, str]:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "cert.json"
        p.write_text(text)
        return _main(["verify", str(p)])


def test_the_json_reader_takes_what_a_float_holds():
    from exo_design.io import parse_json

    assert parse_json('{"a": 12345678901234567890, "b": -1e308}', source="t") == {"a": 12345678901234567890,
                                                                                   "b": -1e308}
    for text in ('{"a": NaN}', '{"a": Infinity}', '{"a": ' + "9" * 310 + "}", "[" * 100000 + "]" * 100000):
        with pytest.raises(ConfigError):
            parse_json(text, source="t")


@pytest.mark.parametrize("field, value", [("q_min", -0.5), ("q_max", 0.5), ("torque_max", 50.0)])
def test_the_schema_and_the_loader_broadcast_the_same_numbers(field, value, tmp_path):
    """One number for every joint: the loader reads it (one rule, config.number_list) and the schema accepts it
    (config.per_joint_schema); an empty list, both refuse."""
    import jsonschema

    from exo_design.design.schema import design_schema
    from exo_design.design.spec import load_design

    base = (REPO / "exo_design" / "data" / "designs" / "paper.toml").read_text()
    extra = {"q_min": "q_min = [-0.5, -0.5, -0.5, -0.5, -0.5]", "q_max": "q_max = [0.5, 0.5, 0.5, 0.5, 0.5]"}
    extra[field] = f"{field} = {value}"
    for bad in (False, True):
        if bad:
            extra[field] = f"{field} = []"
        text = base + '\n[premises]\nkind = "derived"\nconditions = "clinical"\n' + "\n".join(extra.values()) + "\n"
        import tomllib

        doc = tomllib.loads(text)
        p = tmp_path / f"d{int(bad)}.toml"
        p.write_text(text)
        schema_ok = jsonschema.Draft202012Validator(design_schema()).is_valid(doc)
        try:
            design = load_design(p)
            loader_ok = True
        except ConfigError:
            loader_ok = False
        assert schema_ok == loader_ok == (not bad), (field, bad, schema_ok, loader_ok)
        if not bad:
            got = getattr(design.region, field)
            assert got == (value,) * 5


def test_locking_a_joint_twice_is_refused_everywhere(tmp_path):
    code, err = _main(["model", "links", "--links", str(SECOND), "--lock", "shoulder_yaw=0.1", "--lock", "shoulder_yaw=0.2"])
    assert code == 2 and "locked twice" in err and "shoulder_yaw" in err, err
    code, err = _main(["certify", "second-arm", "--set", 'arm.locked=["shoulder_yaw", "shoulder_yaw"]'])
    assert code == 2 and "locked twice" in err and "arm" in err, err
    code, err = _main(["simulate", "second-arm", "--quiet", "--set", 'plant.locked=["shoulder_yaw", "shoulder_yaw=0.1"]'])
    assert code == 2 and "locked twice" in err and "plant" in err, err


# --- no dashboard ---------------------------------------------------------------------------------------------------
@pytest.fixture
def port_8787():
    """Port 8787 held by another process's socket, as a running Dask dashboard holds it (skip if it is taken)."""
    s = socket.socket()
    try:
        s.bind(("0.0.0.0", 8787))
    except OSError:
        s.close()
        pytest.skip("port 8787 is taken on this machine already")
    s.listen()
    yield
    s.close()


def test_a_local_cluster_starts_without_a_dashboard_or_a_port_warning(port_8787):
    from exo_design.campaign import dask_client

    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        with dask_client(scheduler=None, workers=1) as client:
            assert client.submit(sum, [1, 2]).result() == 3
            info = client.scheduler_info()
    assert not [w for w in seen if "8787" in str(w.message) or "dashboard" in str(w.message).lower()]
    assert info.get("services", {}).get("dashboard") != 8787  # its HTTP routes on a free port, no dashboard


def test_a_campaign_with_8787_taken_prints_no_warning(port_8787, tmp_path):
    # --workers 2: a local cluster (two runs without it would run in this process, exo_design.campaign.LOCAL_RUNS)
    r = subprocess.run([sys.executable, "-m", "exo_design.cli", "campaign", "paper-tolerances", "--set", "runs=2",
                        "--workers", "2", "--out", str(tmp_path / "c"), "--quiet"], capture_output=True, text=True,
                       timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stderr == "", r.stderr


# --- a default engine that finishes ---------------------------------------------------------------------------------
def test_a_urdf_arm_gets_the_recursive_engine_and_a_link_table_the_derivation():
    from exo_design.model.core import build_model

    assert build_model("links", links=SECOND).engine == "recursive"
    assert build_model("links").engine == "symbolic"
    assert build_model("links", links=SECOND, engine="symbolic").engine == "symbolic"
