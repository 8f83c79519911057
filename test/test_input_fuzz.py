"""Fuzzing the file inputs (docs/security.md "Inputs"): scenarios, ``--params`` files and bags.

Random bytes, truncated and mutated files, and well-formed YAML with values of the wrong
type go to the scenario loader, the ``--params`` loader, the bag reader (``BagReader`` and
``load_run``, what ``analyze`` reads) and ``recover``. Each either accepts the input or
raises the package's error (ScenarioError, BagInputError) with a one-line message: never
another exception, and the input files keep their bytes. The bag is a small one written
once per module with the package's BagWriter (no ROS graph).

``OMNI_HUMANOID_FUZZ_EXAMPLES`` sets the examples per property (default 25, derandomized so
that ``make test`` is repeatable); a larger value fuzzes deeper.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.serialization import serialize_message

from omni_humanoid_ros.qos import profile_for
from omni_humanoid_ros.topics import ALL_TOPICS, message_class
from omni_humanoid_tools.analysis.run_data import load_run
from omni_humanoid_tools.bag.metadata import METADATA_FILE, qos_profiles_yaml
from omni_humanoid_tools.bag.reader import BagReader
from omni_humanoid_tools.bag.recorder_qos import qos_spec
from omni_humanoid_tools.bag.recovery import recover
from omni_humanoid_tools.bag.writer import BagWriter
from omni_humanoid_tools.errors import BagInputError, ScenarioError
from omni_humanoid_tools.harness import cli
from omni_humanoid_tools.harness.param_files import declared_parameters
from omni_humanoid_tools.harness.scenario import Scenario, load_scenario
from omni_humanoid_tools.harness.sweep import load_sweep_params

REPO = Path(__file__).resolve().parents[1]
FOUR_POINTS = REPO / "config" / "scenarios" / "four_points.yaml"
EXAMPLES = int(os.environ.get("OMNI_HUMANOID_FUZZ_EXAMPLES", "25"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 25,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

#: Any value PyYAML's safe dumper writes: what a hand-edited file can hold in any place.
YAML_VALUES = st.recursive(
    st.none() | st.booleans() | st.text(max_size=12)
    | st.integers() | st.integers(min_value=10**300, max_value=10**400)
    | st.floats(allow_nan=True, allow_infinity=True),
    lambda inner: st.lists(inner, max_size=3)
    | st.dictionaries(st.text(max_size=8) | st.integers(), inner, max_size=3),
    max_leaves=8)


#: What ``expect_input_error`` holds unchanged around ``recover``, which rewrites a damaged
#: bag by design: nothing (no such path).
REWRITTEN = Path("/nonexistent/omni_humanoid_fuzz")


def digest(root: Path) -> dict[str, str]:
    """The SHA-256 of every file under ``root`` (or of ``root`` itself)."""
    files = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
    return {str(p): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


def expect_input_error(kind: type[Exception], call: Callable[[], Any],
                       untouched: Path) -> Any:
    """``call()``'s result, or its ``kind`` error with a one-line message; ``untouched``
    (a file or a folder) keeps its bytes either way. Any other exception fails the test."""
    before = digest(untouched)
    try:
        result = call()
    except kind as exc:
        text = str(exc)
        assert text and "\n" not in text, repr(text)
        result = exc
    assert digest(untouched) == before, "an input file changed"
    return result


# ---------------------------------------------------------------- scenarios and --params


def check_scenario(path: Path) -> None:
    result = expect_input_error(ScenarioError, lambda: load_scenario(path), path)
    if isinstance(result, Scenario):  # accepted: then it is a scenario the harness can run
        assert result.goals and all(math.isfinite(v) for g in result.goals for v in g)
        assert math.isfinite(result.tolerance) and result.tolerance > 0
        assert math.isfinite(result.timeout) and result.timeout > 0
        assert all(math.isfinite(v) for v in result.initial_pose)
        assert 0 <= result.seed < 2**31 - 1
    expect_input_error(ScenarioError, lambda: load_sweep_params(path), path)


@FUZZ
@given(data=st.binary(max_size=400))
def test_random_bytes_as_a_scenario(tmp_path: Path, data: bytes) -> None:
    path = tmp_path / "scenario.yaml"
    path.write_bytes(data)
    check_scenario(path)


@FUZZ
@given(cut=st.integers(0, len(FOUR_POINTS.read_bytes())), junk=st.binary(max_size=4))
def test_a_truncated_or_mangled_scenario(tmp_path: Path, cut: int, junk: bytes) -> None:
    text = FOUR_POINTS.read_bytes()
    path = tmp_path / "scenario.yaml"
    path.write_bytes(text[:cut] + junk + text[cut + len(junk):])
    check_scenario(path)


#: Where a wrong value can go in a scenario: each top-level key, inside the pose and the
#: goals, and as a value or a name of ``params``.
PLACES = ["name", "initial_pose", "goals", "tolerance", "timeout", "controller", "seed",
          "sensor_noise", "params", "unknown_key", "initial_pose.x", "goals.0", "goals.0.1",
          "params.node", "params.value", "params.all"]


@FUZZ
@given(place=st.sampled_from(PLACES), value=YAML_VALUES,
       param=st.sampled_from(sorted({p for ps in declared_parameters().values() for p in ps})))
def test_wrong_types_in_a_scenario(tmp_path: Path, place: str, value: Any, param: str) -> None:
    data = yaml.safe_load(FOUR_POINTS.read_text())
    node = next(n for n, ps in sorted(declared_parameters().items()) if param in ps)
    if place == "initial_pose.x":
        data["initial_pose"] = {"x": value}
    elif place.startswith("goals."):
        goal: list[Any] = [0.5, 0.5]
        if place == "goals.0.1":
            goal[1] = value
        data["goals"] = [goal if place == "goals.0.1" else value, [1.0, 1.0]]
    elif place == "params.node":
        data["params"] = {str(value): {param: 1.0}}
    elif place == "params.value":
        data["params"] = {node: {param: value}}
    elif place == "params.all":
        data["params"] = {"/**": {param: value}}
    else:
        data[place] = value
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    check_scenario(path)
    params = tmp_path / "params.yaml"
    params.write_text(yaml.safe_dump(data.get("params")))
    expect_input_error(ScenarioError, lambda: load_sweep_params(params), params)


@pytest.mark.parametrize(("text", "message"), [
    (b"\xff\xfename: x\n", "is not UTF-8 text: invalid start byte at byte 0"),
    (b"[" * 3000, "is not valid YAML: nested too deeply"),
    (b"a: [1\nb: 2\n", "is not valid YAML: while parsing a flow sequence"),
    (b"tolerance: " + b"9" * 5000 + b"\n", "is not valid YAML: Exceeds the limit"),
    (FOUR_POINTS.read_bytes() + b"\n2: 3\n", "unknown key 2"),
    (FOUR_POINTS.read_bytes().replace(b"tolerance: 0.01", b"tolerance: 1" + b"0" * 400),
     "tolerance: must be finite, got an integer of 401 digits"),
    (FOUR_POINTS.read_bytes() + b"\nseed: 2147483647\n", "seed: must be an integer in [0, "),
    (FOUR_POINTS.read_bytes() + b"\nparams: {position_loop: {horizon_s: fast}}\n",
     "params: position_loop: parameter 'horizon_s' must be a number, got 'fast'"),
    (FOUR_POINTS.read_bytes() + b"\nparams: {'/**': {max_velocity: 0.4}}\n",
     "params: /**: parameter 'max_velocity' must be a list of numbers, got 0.4"),
    (FOUR_POINTS.read_bytes() + b"\nparams: {recorder: {compression: [1]}}\n",
     "params: recorder: parameter 'compression' must be a string"),
], ids=["not-utf8", "deep", "yaml", "huge-literal", "int-key", "huge-int", "seed", "param-type",
        "param-list", "param-string"])
def test_run_refuses_a_bad_scenario_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], text: bytes, message: str) -> None:
    """Each of these once gave a traceback (UnicodeDecodeError, RecursionError, ValueError,
    OverflowError, TypeError) or started the run only for a node to refuse its parameter.
    A key given twice takes its last value (PyYAML)."""
    path = tmp_path / "bad.yaml"
    path.write_bytes(text)
    before = digest(path)
    assert cli.main(["run", str(path), "--out", str(tmp_path / "runs")]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith("omni-humanoid run: error: ") and err.count("\n") == 1, err
    assert str(path) in err and message in err
    assert digest(path) == before and not (tmp_path / "runs").exists()


# ---------------------------------------------------------------- bags


def _odometry(ns: int, x: float) -> Any:
    msg = message_class("nav_msgs/msg/Odometry")()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
    msg.pose.pose.position.x, msg.pose.pose.orientation.w = x, 1.0
    msg.twist.twist.linear.x = 0.1
    return msg


def write_small_bag(bag_dir: Path, compression: str) -> Path:
    """A 2 s run in small chunks: ground truth, estimate, a goal, its reach, loop output
    and diagnostics, the topics ``load_run`` decodes."""
    point_cls = message_class("geometry_msgs/msg/PointStamped")
    messages: list[tuple[int, str, Any]] = []
    for k in range(100):
        ns = 20_000_000 * k
        messages.append((ns, "/sim/ground_truth", _odometry(ns, 0.002 * k)))
        if k % 2 == 0:
            messages.append((ns, "/observer/odom", _odometry(ns, 0.002 * k + 0.001)))
        if k % 5 == 0:
            wheels = message_class("sensor_msgs/msg/JointState")()
            wheels.header.stamp.sec, wheels.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            wheels.name, wheels.velocity = ["fl", "fr", "rl", "rr"], [1.0, -1.0, 1.0, -1.0]
            messages.append((ns, "/wheel_cmd", wheels))
    goal = point_cls()
    goal.header.frame_id, goal.point.x = "odom", 0.2
    messages += [(10_000_000, "/goal_point", goal), (1_900_000_000, "/goal_reached", goal)]
    diag = message_class("diagnostic_msgs/msg/DiagnosticArray")()
    diag.status = [message_class("diagnostic_msgs/msg/DiagnosticStatus")(
        name="acceleration_loop", values=[message_class("diagnostic_msgs/msg/KeyValue")(
            key="configured_rate_hz", value="250")])]
    messages.append((1_000_000_000, "/diagnostics", diag))
    table = {topic.name: topic for topic in ALL_TOPICS}
    with BagWriter(bag_dir, chunk_size=2048, compression=compression,
                   custom_data={"controller": "cascade"}) as bag:
        for name in sorted({topic for _ns, topic, _m in messages}):
            bag.add_topic(name, table[name].type,
                          qos_profiles_yaml([qos_spec(profile_for(table[name].qos))]))
        for ns, topic, msg in sorted(messages, key=lambda item: item[0]):
            bag.write(topic, serialize_message(msg), ns)
    assert len(load_run(bag_dir).truth.t_s) == 100
    return bag_dir


@pytest.fixture(scope="module")
def small_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small bag uncompressed, as the recorder writes by default."""
    return write_small_bag(tmp_path_factory.mktemp("fuzz") / "small_bag", "none")


@pytest.fixture(scope="module")
def small_zstd_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The small bag in zstd chunks (the recorder's ``compression: zstd``)."""
    return write_small_bag(tmp_path_factory.mktemp("fuzz") / "small_bag", "zstd")


def copy_bag(small_bag: Path, tmp_path: Path, name: str = "bag") -> tuple[Path, Path]:
    """A fresh copy of the bag in ``tmp_path``: (its folder, its MCAP file)."""
    target = tmp_path / name
    shutil.rmtree(target, ignore_errors=True)
    shutil.copytree(small_bag, target)
    mcap = next(target.glob("*.mcap"))
    return target, mcap


def read_bag(bag_dir: Path) -> Any:
    """What ``analyze`` reads (without its figures): the run, else the package's error."""
    def read() -> Any:
        with BagReader(bag_dir) as bag:
            bag.metadata()
            bag.message_counts()
        return load_run(bag_dir)
    return expect_input_error(BagInputError, read, bag_dir)


@FUZZ
@given(fraction=st.floats(0.0, 1.0, exclude_max=True), keep_metadata=st.booleans())
def test_a_truncated_bag_is_refused_then_recovered(
        small_bag: Path, tmp_path: Path, fraction: float, keep_metadata: bool) -> None:
    bag_dir, mcap = copy_bag(small_bag, tmp_path)
    size = mcap.stat().st_size
    with mcap.open("r+b") as stream:
        stream.truncate(int(fraction * size))
    if not keep_metadata:
        (bag_dir / METADATA_FILE).unlink()
    assert isinstance(read_bag(bag_dir), BagInputError)  # no footer: run recover first
    # recover rewrites the damaged file by design: no input is held unchanged (REWRITTEN)
    report = expect_input_error(BagInputError, lambda: recover(bag_dir), REWRITTEN)
    if isinstance(report, BagInputError):
        return
    assert report.messages <= 100 + 100 // 2 + 100 // 5 + 3
    result = read_bag(bag_dir)  # recovered: it reads, or holds no ground truth to analyse
    if isinstance(result, BagInputError):
        assert "no /sim/ground_truth" in str(result)
    else:  # the whole records before the cut: a prefix of the run
        truth = load_run(small_bag).truth.t_s
        assert list(result.truth.t_s) == list(truth[:len(result.truth.t_s)])


@FUZZ
@given(flips=st.lists(st.tuples(st.floats(0.0, 1.0, exclude_max=True), st.integers(1, 255)),
                      min_size=1, max_size=4), zstd=st.booleans())
def test_a_bag_with_flipped_bytes(small_bag: Path, small_zstd_bag: Path, tmp_path: Path,
                                  flips: list[tuple[float, int]], zstd: bool) -> None:
    """Read as it is, then without metadata.yaml, then after ``recover``: the recovered
    bag reads too (the damage may have been in the data, the summary or a CRC)."""
    bag_dir, mcap = copy_bag(small_zstd_bag if zstd else small_bag, tmp_path)
    data = bytearray(mcap.read_bytes())
    for where, mask in flips:
        data[int(where * len(data))] ^= mask
    mcap.write_bytes(bytes(data))
    read_bag(bag_dir)
    (bag_dir / METADATA_FILE).unlink()
    read_bag(bag_dir)
    expect_input_error(BagInputError, lambda: recover(bag_dir), REWRITTEN)
    read_bag(bag_dir)


@FUZZ
@given(data=st.binary(max_size=300), magic=st.booleans())
def test_random_bytes_as_a_bag(small_bag: Path, tmp_path: Path, data: bytes,
                               magic: bool) -> None:
    bag_dir, mcap = copy_bag(small_bag, tmp_path)
    mcap.write_bytes((b"\x89MCAP0\r\n" if magic else b"") + data)
    assert isinstance(read_bag(bag_dir), BagInputError)
    (bag_dir / METADATA_FILE).write_bytes(data)
    assert isinstance(read_bag(bag_dir), BagInputError)


def _replace(tree: Any, path: list[int], value: Any) -> Any:
    """``tree`` with the node that ``path`` picks (each step an index into the mappings'
    keys or the lists' items, modulo their length) replaced by ``value``."""
    if not path or not isinstance(tree, dict | list) or not tree:
        return value
    if isinstance(tree, dict):
        key = list(tree)[path[0] % len(tree)]
        return {**tree, key: _replace(tree[key], path[1:], value)}
    i = path[0] % len(tree)
    return [*tree[:i], _replace(tree[i], path[1:], value), *tree[i + 1:]]


@FUZZ
@given(path=st.lists(st.integers(0, 40), min_size=1, max_size=6), value=YAML_VALUES)
def test_wrong_types_in_metadata_yaml(small_bag: Path, tmp_path: Path, path: list[int],
                                      value: Any) -> None:
    bag_dir, _mcap = copy_bag(small_bag, tmp_path)
    meta = bag_dir / METADATA_FILE
    meta.write_text(yaml.safe_dump(_replace(yaml.safe_load(meta.read_text()), path, value)))
    read_bag(bag_dir)


def test_analyze_and_recover_refuse_a_bad_bag_folder_in_one_line(
        small_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cases: dict[str, Callable[[Path, Path], None]] = {
        "random-mcap": lambda d, m: m.write_bytes(os.urandom(500)),
        "metadata-garbage": lambda d, m: (d / METADATA_FILE).write_bytes(b"\xff\x00\x81"),
        "metadata-types": lambda d, m: (d / METADATA_FILE).write_text(
            "rosbag2_bagfile_information: {version: nine}\n"),
        "truncated": lambda d, m: m.write_bytes(m.read_bytes()[:1000]),
    }
    for name, damage in cases.items():
        bag_dir, mcap = copy_bag(small_bag, tmp_path, name)
        damage(bag_dir, mcap)
        # recover rewrites metadata.yaml and repairs a truncated file: only analyze here
        for command in (["analyze"], ["recover"]) if name == "random-mcap" else (["analyze"],):
            before = digest(bag_dir)
            assert cli.main([*command, str(bag_dir)]) == cli.EXIT_BAD_INPUT, (name, command)
            err = capsys.readouterr().err
            assert err.startswith(f"omni-humanoid {command[0]}: error: ") and \
                err.count("\n") == 1, (name, err)
            assert digest(bag_dir) == before, (name, command)


# ---------------------------------------------------------------- command lines


@pytest.mark.parametrize(("argv", "message"), [
    (["run", str(FOUR_POINTS), "--out", "{file}"], "error: --out {file}: File exists"),
    (["bench", "plant", "--duration", "-1"], "duration_s must be positive and finite"),
    (["bench", "plant", "--duration", "inf"], "duration_s must be positive and finite"),
    (["bench", "plant", "--time-step", "0"], "time_step_s must be in (0, 0.05], got 0.0"),
    (["bench", "recorder", "--rate-hz", "0"], "rate_hz must be positive and finite"),
    (["bench", "recorder", "--duration", "nan"], "duration_s must be positive and finite"),
], ids=["run-out-is-a-file", "plant-negative", "plant-inf", "plant-step-0", "recorder-rate-0",
        "recorder-nan"])
def test_commands_refuse_bad_options_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
        message: str) -> None:
    """These gave tracebacks (FileExistsError, ValueError, OverflowError) with exit 1, or
    (a time step of 0) ran with the default step instead."""
    taken = tmp_path / "taken"
    taken.write_text("")
    argv = [a.format(file=taken) for a in argv]
    assert cli.main(argv) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert err.startswith(f"omni-humanoid {argv[0]}: error: ") and err.count("\n") == 1, err
    assert message.format(file=taken) in err
