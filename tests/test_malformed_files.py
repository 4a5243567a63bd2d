"""Every malformed file named: policy files, checkpoints, scenario metadata, networks and results files.

A bad file raises the package's :class:`MalformedFileError` in one line that names the file and
says what it looks like; a results file's bad line is a warning naming the file and the line.
The property tests throw random bytes and mutated copies of a committed policy at every loader
and accept only a load or the package's own error.
"""

from __future__ import annotations

import io
import json
import logging
import shutil
import zipfile
from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from conftest import MAPPING, write_plain_xml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from saint_torchrl.environment.malformed import MalformedFileError, describe_file
from saint_torchrl.environment.scenarios import Scenario
from saint_torchrl.method.checkpoints import save_checkpoint
from saint_torchrl.method.policy_file import PolicyFile, load_agents, load_checkpoint, load_greedy_policy
from saint_torchrl.reproduction import RunSpec, load_results, make_policy, run_sweep

ROOT = Path(__file__).resolve().parents[1]
POLICY = ROOT / "docs/results/paper-regime-event/saint-onramp-s0-policy.pt"
POLICY_BYTES = POLICY.read_bytes()


def torch_bytes(obj: object) -> bytes:
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return buffer.getvalue()


def policy_state() -> dict:
    return torch.load(POLICY, weights_only=True)


def edited(edit: Callable[[dict], None]) -> bytes:
    """The committed policy with ``edit`` applied to its loaded dict, saved again."""
    state = policy_state()
    edit(state)
    return torch_bytes(state)


def a_zip() -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("notes.txt", "not weights")
    return buffer.getvalue()


class _Unsafe:
    def __reduce__(self):
        return (print, ("ran",))


# name -> (the file's bytes, what the message says it is)
BAD_FILES: dict[str, tuple[Callable[[], bytes], str]] = {
    "text": (lambda: b"hello, this is not a policy\n", "is a text file"),
    "text starting with #": (lambda: b"# a comment\nweights = 1\n", "is a text file"),
    "json": (lambda: json.dumps({"config": {}, "frames": 0, "actors": {}}).encode(), "is a JSON file"),
    "random bytes": (lambda: bytes(range(7, 256)) * 4, "holds binary data"),
    "zip, not torch": (a_zip, "is a zip archive but not a torch file (it holds notes.txt)"),
    "empty": (lambda: b"", "is empty"),
    "truncated": (lambda: POLICY_BYTES[: len(POLICY_BYTES) // 3], "is truncated"),
    "plain state_dict": (lambda: torch_bytes(torch.nn.Linear(13, 4).state_dict()), "a plain state_dict of 2 tensors"),
    "foreign keys": (lambda: torch_bytes({"model": {}, "optimizer": {}, "epoch": 3}), "without the keys"),
    "a list": (lambda: torch_bytes([1, 2, 3]), "holding a list"),
    "missing actors": (lambda: edited(lambda s: s.pop("actors")), "without the keys"),
    "config not a dict": (lambda: edited(lambda s: s.update(config=[1])), "config is a list"),
    "another method": (lambda: edited(lambda s: s["config"].update(method="sac")), "of method 'sac'"),
    "another algorithm": (lambda: edited(lambda s: s["config"].update(algorithm="a2c")), "of algorithm 'a2c'"),
    "weights of another shape": (lambda: edited(lambda s: s["config"].update(hidden=29)), "do not fit"),
    "an agent's weights missing": (lambda: edited(lambda s: s["actors"].pop("ttc")), "without the weights of the ttc"),
    "unknown agent setting": (lambda: edited(lambda s: s["config"].update(agent={"widht": 3})), "does not build"),
    "a checkpoint": (lambda: torch_bytes({"config": {}, "frames": 0, "agents": {}}), "is a saint-torchrl checkpoint"),
    "unsafe objects": (lambda: torch_bytes({"config": {}, "frames": 0, "actors": _Unsafe()}), "refused unread"),
}
# the loaders that read a policy file, as the recipes call them
POLICY_LOADERS: dict[str, Callable[[Path], object]] = {
    "PolicyFile.read": PolicyFile.read,
    "load_agents": load_agents,
    "load_greedy_policy": load_greedy_policy,  # recipes/compare.py --saint-run
    "make_policy": lambda path: make_policy("saint", path),  # recipes/watch.py, the sweeps of evaluate.py
    "a run folder": lambda path: load_agents(path.parent),
}
# only PolicyFile.read stops at the keys (build_agents reads the rest); the others also read the config and the weights
LOADS_THE_FILE_ONLY = {"another method", "another algorithm", "weights of another shape", "an agent's weights missing"}
LOADS_THE_FILE_ONLY |= {"unknown agent setting"}


def assert_names(error: pytest.ExceptionInfo, path: Path, says: str) -> None:
    message = str(error.value)
    assert message.startswith(str(path)), message
    assert says in message and "\n" not in message, message


@pytest.mark.parametrize("loader", POLICY_LOADERS, ids=str)
@pytest.mark.parametrize("kind", BAD_FILES, ids=str)
def test_a_bad_policy_file_is_named_with_what_it_looks_like(tmp_path, kind, loader):
    content, says = BAD_FILES[kind]
    path = tmp_path / "run" / "policy.pt"
    path.parent.mkdir()
    path.write_bytes(content())
    if loader == "PolicyFile.read" and kind in LOADS_THE_FILE_ONLY:
        run = PolicyFile.read(path)
        assert run.frames == 42000  # its keys are a policy's: rebuilding it fails
        with pytest.raises(MalformedFileError) as error:
            run.build_agents()
        assert_names(error, path, says)
        return
    with pytest.raises(MalformedFileError) as error:
        POLICY_LOADERS[loader](path)
    assert_names(error, path, says)


CHECKPOINT_SAYS = {
    **{kind: says for kind, (_, says) in BAD_FILES.items() if kind in ("text", "json", "random bytes", "empty")},
    "zip, not torch": "is a zip archive but not a torch file",
    "plain state_dict": "a plain state_dict",
    "foreign keys": "without the keys a saint-torchrl checkpoint has (agents, config, frames",
    "missing actors": "without the keys a saint-torchrl checkpoint has",
    "another method": "is a saint-torchrl policy file (actor weights only), not a checkpoint",
}


@pytest.mark.parametrize("loader", ["load_checkpoint", "load_agents"])
@pytest.mark.parametrize("kind", CHECKPOINT_SAYS, ids=str)
def test_a_bad_checkpoint_is_named_with_what_it_looks_like(tmp_path, kind, loader):
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(BAD_FILES[kind][0]())
    with pytest.raises(MalformedFileError) as error:
        (load_checkpoint if loader == "load_checkpoint" else load_agents)(path)
    assert_names(error, path, CHECKPOINT_SAYS[kind])
    assert "start anew" in str(error.value)  # no checkpoint before it to name


def test_a_checkpoint_of_another_method_or_shape_is_named(tmp_path):
    path = tmp_path / "checkpoint.pt"
    save_checkpoint(path, {"config": {"method": "sac"}, "frames": 1, "agents": {}})
    with pytest.raises(MalformedFileError) as error:
        load_agents(path)
    assert_names(error, path, "of method 'sac'")
    config = PolicyFile.read(POLICY).config
    config["agent"]["hidden"] = 10**9  # would be 50 GB of layers
    save_checkpoint(path, {"config": config, "frames": 1, "agents": {"acc": {}, "ttc": {}}})
    with pytest.raises(MalformedFileError) as error:
        load_agents(path)
    assert_names(error, path, "hidden=1000000000, wider than any of its weights")
    assert "checkpoint.previous.pt: move it over checkpoint.pt" in str(error.value)  # the one saved before


def test_describe_file_tells_torch_files_from_others(tmp_path):
    legacy = tmp_path / "legacy.pt"
    torch.save({"a": torch.zeros(2)}, legacy, _use_new_zipfile_serialization=False)
    assert describe_file(legacy) == describe_file(POLICY) == "is a torch file"
    (tmp_path / "bom.json").write_bytes(b'\xef\xbb\xbf{"a": [1]}')
    assert describe_file(tmp_path / "bom.json") == "is a JSON file"
    (tmp_path / "net.xml").write_text("  <net/>")
    assert describe_file(tmp_path / "net.xml") == "is an XML file"
    (tmp_path / "long.txt").write_text("aé" * 30_000)  # the part read ends inside a character
    assert describe_file(tmp_path / "long.txt") == "is a text file"
    (tmp_path / "bad.txt").write_bytes(b"a" * 65_534 + b"\xc3t more text")  # a broken one at the same place
    assert describe_file(tmp_path / "bad.txt").startswith("holds binary data")


# --- property tests: only a load or the package's own error ---------------------------------------------------


def damaged(original: bytes) -> st.SearchStrategy[bytes]:
    """Random bytes, and ``original`` truncated or with a few bytes overwritten."""
    truncated = st.integers(0, len(original) - 1).map(lambda n: original[:n])
    flips = st.lists(st.tuples(st.integers(0, len(original) - 1), st.integers(0, 255)), min_size=1, max_size=4)

    def flip(changes: list[tuple[int, int]]) -> bytes:
        data = bytearray(original)
        for where, value in changes:
            data[where] = value
        return bytes(data)

    return st.one_of(st.binary(max_size=512), truncated, flips.map(flip))


def mutated_bytes() -> st.SearchStrategy[bytes]:
    """Random bytes, and the committed policy truncated, with bytes overwritten, or cut and spliced."""
    spliced = st.tuples(st.integers(0, len(POLICY_BYTES)), st.binary(max_size=64)).map(
        lambda cut: POLICY_BYTES[: cut[0]] + cut[1] + POLICY_BYTES[cut[0] :]
    )
    return st.one_of(damaged(POLICY_BYTES), spliced)


VALUES = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True),
    st.text(max_size=8),
    st.lists(st.integers(-5, 5), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(-5, 5), max_size=2),
    st.just(torch.zeros(3)),
)


@st.composite
def mutated_policies(draw) -> bytes:
    """The committed policy's dict with one key renamed, one value replaced or one entry removed, at any depth."""
    state = policy_state()
    holder: object = state
    while isinstance(holder, dict) and holder and draw(st.booleans()):  # walk down a random path
        child = holder[draw(st.sampled_from(sorted(holder, key=str)))]
        if not isinstance(child, dict) or not child:
            break
        holder = child
    assert isinstance(holder, dict)
    key = draw(st.sampled_from(sorted(holder, key=str)))
    change = draw(st.sampled_from(["rename", "replace", "remove"]))
    if change == "rename":
        holder[draw(st.one_of(st.text(max_size=6), st.integers(-3, 3)))] = holder.pop(key)
    elif change == "replace":
        holder[key] = draw(VALUES)
    else:
        del holder[key]
    return torch_bytes(state)


def loads_or_names_the_file(tmp_path: Path, content: bytes) -> None:
    folder = tmp_path / "run"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir()
    for name in ("policy.pt", "checkpoint.pt"):
        path = folder / name
        path.write_bytes(content)
        loaders = (load_checkpoint, load_agents) if name == "checkpoint.pt" else (*POLICY_LOADERS.values(),)
        for loader in loaders:
            try:
                loader(path)
            except MalformedFileError as error:
                assert str(error).startswith(str(path)) and "\n" not in str(error), str(error)
            except ValueError as error:  # make_policy's own: a trained run of another method than asked for
                assert loader is POLICY_LOADERS["make_policy"] and "checkpoint" in str(error), repr(error)
        path.unlink()


FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FAST
@given(content=mutated_bytes())
def test_random_and_damaged_bytes_load_or_name_the_file(tmp_path, content):
    loads_or_names_the_file(tmp_path, content)


@FAST
@given(content=mutated_policies())
def test_a_policy_with_keys_changed_loads_or_names_the_file(tmp_path, content):
    loads_or_names_the_file(tmp_path, content)


@FAST
@given(data=st.data())
def test_damaged_metadata_networks_and_results_load_or_name_the_file(catalogue, road_net, tmp_path, data):
    """Scenario metadata and networks load or raise the package's error naming them; results files always load."""
    toml = catalogue / "scenario.toml"
    toml.write_bytes(data.draw(damaged(ONRAMP_TOML.encode()), label="scenario.toml"))
    try:
        Scenario.load("onramp")
    except MalformedFileError as error:
        assert str(error).startswith(str(toml)) and "\n" not in str(error), str(error)
    net = tmp_path / "mine.net.xml"
    net.write_bytes(data.draw(damaged(road_net.read_bytes()), label="network"))
    try:
        Scenario.from_network(net, MAPPING)
    except MalformedFileError as error:
        assert str(error).startswith(str(net)) and "\n" not in str(error), str(error)
    except ValueError as error:  # the mapping's checks: a role's edge the damaged network lacks, naming it
        assert str(net) in str(error) and "\n" not in str(error), str(error)
    results = tmp_path / "results.jsonl"
    row = json.dumps({"run_id": "r1", "harness_version": 1, "mean_speed": 3.0}) + "\n"
    results.write_bytes(data.draw(damaged((row * 3).encode()), label="results"))
    assert all(isinstance(key, str) for key in load_results(results, current_only=False))


# --- scenario metadata and networks ---------------------------------------------------------------------------


@pytest.fixture
def catalogue(tmp_path, monkeypatch, tmp_path_factory) -> Path:
    """A copy of the on-ramp scenario in a catalogue of its own (networks cached across the tests)."""
    shutil.copytree(ROOT / "envs" / "onramp", tmp_path / "envs" / "onramp")
    monkeypatch.setenv("SAINT_TORCHRL_ENVS", str(tmp_path / "envs"))
    monkeypatch.setenv("SAINT_TORCHRL_CACHE", str(tmp_path_factory.getbasetemp() / "network-cache"))
    return tmp_path / "envs" / "onramp"


ONRAMP_TOML = (ROOT / "envs" / "onramp" / "scenario.toml").read_text()
BAD_METADATA = {
    "not TOML": (ONRAMP_TOML.replace('kind = "onramp"', "kind = onramp"), "is a text file, not valid TOML"),
    "JSON": (json.dumps({"kind": "onramp"}), "is a JSON file, not valid TOML"),
    "binary": (bytes(range(256)), "holds binary data"),
    "empty": ("", "is empty"),
    "no roads": (ONRAMP_TOML.replace("[roads]", "[rodas]"), "lacks roads"),
    "a table that is a number": ("traffic = 3\n" + ONRAMP_TOML.replace("[traffic]\n", ""), "traffic must be a table"),
    "unknown key": (ONRAMP_TOML.replace("ramp_length =", "ramp_lenght ="), "unknown keys ['ramp_lenght']"),
    "a key twice": (ONRAMP_TOML.replace("[traffic]", "[traffic]\nramp_length = 3.0"), "in more than one table"),
    "sources not files": (ONRAMP_TOML.replace('nodes = "onramp.nod.xml"', "nodes = 3"), "[sources] names"),
    "a source missing": (ONRAMP_TOML.replace("onramp.nod.xml", "gone.nod.xml"), "gone.nod.xml' does not exist"),
    "a bad value": (ONRAMP_TOML.replace("ramp_length = 360.0", "ramp_length = -1.0"), "ramp_length must be > 0"),
    "an edge not there": (ONRAMP_TOML.replace('exit_edge = "main_out"', 'exit_edge = "gone"'), "exit_edge 'gone'"),
}


@pytest.mark.parametrize("kind", BAD_METADATA, ids=str)
def test_bad_scenario_metadata_is_named(catalogue, kind):
    content, says = BAD_METADATA[kind]
    path = catalogue / "scenario.toml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(MalformedFileError) as error:
        Scenario.load("onramp")
    assert_names(error, path, says)


BAD_SOURCES = {
    "text": (b"just words", "is a text file, not well-formed plain-XML nodes"),
    "cut XML": ((ROOT / "envs/onramp/onramp.nod.xml").read_bytes()[:300], "is an XML file, not well-formed"),
    "the edges file": ((ROOT / "envs/onramp/onramp.edg.xml").read_bytes(), "holds plain-XML edges where the nodes"),
}


@pytest.mark.parametrize("kind", BAD_SOURCES, ids=str)
def test_a_bad_plain_xml_source_is_named(catalogue, kind):
    content, says = BAD_SOURCES[kind]
    path = catalogue / "onramp.nod.xml"
    path.write_bytes(content)
    with pytest.raises(MalformedFileError) as error:
        Scenario.load("onramp")
    assert_names(error, path, says)


def test_a_source_netconvert_refuses_is_named(tmp_path, monkeypatch):
    monkeypatch.setenv("SAINT_TORCHRL_CACHE", str(tmp_path / "cache"))
    nodes, edges = write_plain_xml(tmp_path)
    edges.write_text(edges.read_text().replace('from="a"', 'from="nowhere"'))
    with pytest.raises(MalformedFileError, match=r"netconvert could not build 'road' from .*Error: .*'nowhere'") as e:
        Scenario.from_plain_xml(nodes, edges, None, MAPPING, name="road")
    assert "\n" not in str(e.value)


NETWORK_KINDS = ["text", "JSON", "empty", "binary", "a torch file", "truncated", "plain-XML nodes", "another XML"]
NETWORK_KINDS += ["no lanes", "a lane without length", "a lane of bad length", "a lane without index"]


def bad_networks(road_net: Path) -> dict[str, tuple[bytes, str]]:
    good = road_net.read_text()
    return {
        "text": (b"a road", "is a text file, not a well-formed SUMO network"),
        "JSON": (b'{"edges": []}', "is a JSON file, not a well-formed SUMO network"),
        "empty": (b"", "is empty (0 bytes), not a well-formed SUMO network"),
        "binary": (bytes(range(256)), "holds binary data"),
        "a torch file": (POLICY_BYTES, "is a torch file, not a well-formed SUMO network"),
        "truncated": (good.encode()[: len(good) // 2], "is an XML file, not a well-formed SUMO network"),
        "plain-XML nodes": (b"<nodes><node id='a' x='0' y='0'/></nodes>", "is plain-XML nodes, not a SUMO network"),
        "another XML": (b"<routes><vehicle id='v'/></routes>", "is an XML file of <routes>, not a SUMO network"),
        "no lanes": (b"<net version='1.20'></net>", "is a SUMO network without a single lane"),
        "a lane without length": (good.replace(' length="', ' lenght="', 1).encode(), "has length None"),
        "a lane of bad length": (good.replace(' length="', ' length="-', 1).encode(), "not metres"),
        "a lane without index": (good.replace('id="up_0"', 'id="up"').encode(), "lane id 'up'"),
    }


@pytest.mark.parametrize("kind", NETWORK_KINDS, ids=str)
def test_a_bad_network_is_named(road_net, tmp_path, kind):
    content, says = bad_networks(road_net)[kind]
    path = tmp_path / "mine.net.xml"
    path.write_bytes(content)
    with pytest.raises(MalformedFileError) as error:
        Scenario.from_network(path, MAPPING)
    assert_names(error, path, says)


# --- results files ---------------------------------------------------------------------------------------------


def test_a_results_file_with_broken_lines_warns_and_reruns_their_runs(tmp_path, caplog):
    spec = RunSpec.make(
        method="base", run=0, seed=1, experiment="e", scenario="onramp", x=0.2, penetration_rate=0.2, episode_length=5.0
    )
    other = RunSpec.make(
        method="base", run=1, seed=2, experiment="e", scenario="onramp", x=0.2, penetration_rate=0.2, episode_length=5.0
    )
    results = tmp_path / "results.jsonl"
    kept = {**other.record(), "mean_speed": 1.0}
    results.write_bytes(
        b"[1, 2]\n"  # JSON, not a row
        + b'{"mean_speed": 3}\n'  # a row without its run_id
        + b"\xff\xfe binary \x00\n"  # not text
        + (json.dumps(kept) + "\n").encode()
        + b'{"run_id": "'
        + spec.run_id.encode()
        + b'", "mean_sp'  # cut by an interrupted write
    )
    with caplog.at_level(logging.WARNING, logger="saint_torchrl.reproduction.sweeps"):
        assert list(load_results(results)) == [other.run_id]
    warned = [record.getMessage() for record in caplog.records]
    assert [message.split(" is not a result row")[0] for message in warned] == [f"{results}:{n}" for n in (1, 2, 3, 5)]
    assert all("its run is redone" in message for message in warned)
    assert set(run_sweep([spec, other], results, workers=1)) == {spec.run_id, other.run_id}
    assert load_results(results)[other.run_id]["mean_speed"] == 1.0  # kept, not rerun
    assert "mean_speed" in load_results(results)[spec.run_id]  # the cut one: run again
