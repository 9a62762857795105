"""The loader: positions, YAML 1.2 scalars, limits, and never a traceback."""

from __future__ import annotations

import time
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from openral_cfg.description.loader import MAX_FILE_BYTES, load, resolve_plain


def write(tmp_path: Path, text: str | bytes, name: str = "robot.yaml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def codes(path: Path) -> list[tuple[str, int, int]]:
    return [(d.code, d.line, d.col) for d in load(path).diagnostics]


def test_positions_of_keys_and_list_items(tmp_path: Path) -> None:
    path = write(tmp_path, "a: 1\nsensors:\n  - name: cam\n    frame_id: x\n  - [1, 2]\n")
    doc = load(path).doc
    assert doc is not None
    assert doc.data == {"a": 1, "sensors": [{"name": "cam", "frame_id": "x"}, [1, 2]]}
    assert doc.positions[("a",)] == (1, 1)
    assert doc.positions[("sensors",)] == (2, 1)
    assert doc.positions[("sensors", 0)] == (3, 5)
    assert doc.positions[("sensors", 0, "frame_id")] == (4, 5)
    assert doc.positions[("sensors", 1, 1)] == (5, 9)
    # An unrecorded path falls back to its nearest recorded parent.
    assert doc.pos(("sensors", 0, "intrinsics", "fx")) == (3, 5)


def test_yaml12_scalars() -> None:
    assert resolve_plain("true") is True and resolve_plain("False") is False
    assert resolve_plain("on") == "on" and resolve_plain("yes") == "yes"
    assert resolve_plain("~") is None and resolve_plain("null") is None
    assert resolve_plain("0x1f") == 31 and resolve_plain("0o17") == 15
    assert resolve_plain("1e3") == 1000.0 and resolve_plain("-.5") == -0.5
    assert resolve_plain("2001-12-14") == "2001-12-14"  # no timestamps
    assert resolve_plain("1_000") == "1_000"  # YAML 1.1 underscores are text in 1.2
    assert resolve_plain(".inf") == float("inf")


def test_quoted_yaml11_words_are_fine(tmp_path: Path) -> None:
    doc = load(write(tmp_path, 'a: "on"\nb: !!str yes\n')).doc
    assert doc is not None and doc.data == {"a": "on", "b": "yes"}


def test_yaml11_booleans_any_case_as_key_or_value(tmp_path: Path) -> None:
    found = codes(write(tmp_path, "a: On\nb: [NO, y]\nOff: 1\n"))
    assert found == [("OR109", 1, 4), ("OR109", 2, 5), ("OR109", 2, 9), ("OR109", 3, 1)]


def test_all_load_errors_in_one_pass(tmp_path: Path) -> None:
    text = "a: 1\na: 2\nb: !!python/name:os.system\nc: off\nd: !!set {x}\n"
    found = [c for c, _, _ in codes(write(tmp_path, text))]
    assert found == ["OR106", "OR107", "OR109", "OR107"]


def test_unsafe_tag_is_never_constructed(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    text = f'name: !!python/object/apply:os.system ["touch {marker}"]\n'
    assert [c for c, _, _ in codes(write(tmp_path, text))] == ["OR107"]
    assert not marker.exists()


def test_file_over_one_mib_is_refused_before_parsing(tmp_path: Path) -> None:
    path = write(tmp_path, "a: " + "x" * MAX_FILE_BYTES + "\n")
    assert codes(path) == [("OR101", 0, 0)]


def test_billion_laughs_is_refused_quickly(tmp_path: Path) -> None:
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for prev, cur in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{cur}: &{cur} [" + ",".join([f"*{prev}"] * 10) + "]")
    path = write(tmp_path, "\n".join(lines) + "\n")
    start = time.perf_counter()
    found = codes(path)
    assert time.perf_counter() - start < 0.5
    assert [c for c, _, _ in found] == ["OR108"]


def test_small_aliases_are_allowed(tmp_path: Path) -> None:
    doc = load(write(tmp_path, "a: &v [1, 2]\nb: *v\n")).doc
    assert doc is not None and doc.data == {"a": [1, 2], "b": [1, 2]}


def test_invalid_utf8_position(tmp_path: Path) -> None:
    assert codes(write(tmp_path, b"a: 1\nb: \xc3\x28\n")) == [("OR102", 2, 4)]


def test_bom_is_accepted(tmp_path: Path) -> None:
    doc = load(write(tmp_path, "\ufeffa: 1\n".encode())).doc
    assert doc is not None and doc.data == {"a": 1}


def test_empty_and_comment_only_and_null(tmp_path: Path) -> None:
    assert codes(write(tmp_path, "", "e.yaml")) == [("OR103", 0, 0)]
    assert codes(write(tmp_path, "# nothing\n", "c.yaml")) == [("OR103", 0, 0)]
    assert codes(write(tmp_path, "---\n", "d.yaml")) == [("OR103", 0, 0)]
    assert [c for c, _, _ in codes(write(tmp_path, "just text\n", "s.yaml"))] == ["OR105"]


def test_syntax_error_has_parser_position(tmp_path: Path) -> None:
    assert codes(write(tmp_path, "a: 1\n b: 2\n")) == [("OR104", 2, 3)]


def test_second_document(tmp_path: Path) -> None:
    assert codes(write(tmp_path, "a: 1\n---\nb: 2\n")) == [("OR111", 3, 1)]


def test_missing_path_and_directory(tmp_path: Path) -> None:
    assert codes(tmp_path / "nope.yaml") == [("OR110", 0, 0)]
    assert codes(tmp_path) == [("OR110", 0, 0)]


def test_reads_the_mjcf_text(tmp_path: Path) -> None:
    (tmp_path / "m.xml").write_text("<mujoco/>")
    doc = load(write(tmp_path, "sim: {mjcf: m.xml, base_body: b}\n")).doc
    assert doc is not None and doc.mjcf_text == "<mujoco/>"
    assert doc.mjcf_path == (tmp_path / "m.xml").resolve()


def test_mjcf_link_out_of_the_folder_is_not_read(tmp_path: Path) -> None:
    robot = tmp_path / "robot"
    robot.mkdir()
    (tmp_path / "secret.xml").write_text("<mujoco/>")
    (robot / "m.xml").symlink_to(tmp_path / "secret.xml")
    result = load(write(robot, "sim:\n  mjcf: m.xml\n"))
    assert result.doc is not None and result.doc.mjcf_text is None
    assert [(d.code, d.line) for d in result.diagnostics] == [("OR316", 2)]


def test_unsafe_mjcf_path_is_left_to_validation(tmp_path: Path) -> None:
    result = load(write(tmp_path, "sim: {mjcf: ../m.xml}\n"))
    assert result.doc is not None and result.doc.mjcf_text is None
    assert result.diagnostics == ()


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.text(max_size=200), st.binary(max_size=200)))
def test_never_raises_on_arbitrary_input(tmp_path_factory: object, data: str | bytes) -> None:
    folder = tmp_path_factory.mktemp("fuzz")  # type: ignore[attr-defined]
    path = folder / "robot.yaml"
    path.write_bytes(data.encode("utf-8", "surrogatepass") if isinstance(data, str) else data)
    result = load(path)
    assert result.doc is not None or result.diagnostics  # a refusal always says why


@settings(max_examples=200, deadline=None)
@given(
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.text(max_size=8),
        lambda inner: (
            st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
        ),
        max_leaves=20,
    )
)
def test_yaml_structure_fuzz(tmp_path_factory: object, value: object) -> None:
    import yaml

    folder = tmp_path_factory.mktemp("fuzzy")  # type: ignore[attr-defined]
    path = folder / "robot.yaml"
    path.write_text(yaml.safe_dump({"root": value}, allow_unicode=True))
    load(path)  # must not raise, whatever the structure
