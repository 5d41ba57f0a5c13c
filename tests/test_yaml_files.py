"""The one YAML reader: YAML 1.2 core-schema values, and hostile documents refused with the line."""

from __future__ import annotations

import math

import pytest

from cosim.errors import InputError
from cosim.yaml_files import MAX_EXPANDED_NODES, read_yaml


def read(tmp_path, text: str):
    path = tmp_path / "file.yaml"
    path.write_text(text)
    return read_yaml(path)


@pytest.mark.parametrize(
    "written, expected",
    [
        ("1e-3", 0.001),
        ("1E5", 100000.0),
        ("2.5e+3", 2500.0),
        ("-2e-3", -0.002),
        (".5", 0.5),
        ("1.", 1.0),
        ("-7", -7),
        ("+3", 3),
        ("010", 10),  # YAML 1.1: octal 8
        ("0x1F", 31),
        ("0o17", 15),
        ("true", True),
        ("False", False),
        ("yes", "yes"),  # YAML 1.1: True
        ("no", "no"),
        ("on", "on"),
        ("off", "off"),
        ("y", "y"),
        ("1:30", "1:30"),  # YAML 1.1: 90
        ("1_000", "1_000"),  # YAML 1.1: 1000
        ("2026-01-31", "2026-01-31"),  # YAML 1.1: a date
        ("null", None),
        ("~", None),
        ("", None),
        (".inf", math.inf),
        ("-.Inf", -math.inf),
    ],
)
def test_scalars_are_read_by_the_yaml_1_2_core_schema(tmp_path, written, expected):
    value = read(tmp_path, f"key: {written}\n")["key"]
    assert value == expected and type(value) is type(expected)


def test_nan_is_a_float_nan(tmp_path):
    assert math.isnan(read(tmp_path, "key: .nan\n")["key"])


def test_every_duplicate_key_is_named_with_its_lines(tmp_path):
    text = "name: a\ncontroller: {type: lqr}\ntime:\n  stop: 1\n  stop: 2\ncontroller: {type: odrc}\n"
    with pytest.raises(InputError) as caught:
        read(tmp_path, text)
    assert caught.value.problems == [
        f"{tmp_path / 'file.yaml'}: line 5, column 3: time.stop: duplicate key 'stop' (first given on line 4); "
        "each key may appear once in a mapping",
        f"{tmp_path / 'file.yaml'}: line 6, column 1: controller: duplicate key 'controller' (first given on line 2); "
        "each key may appear once in a mapping",
    ]


@pytest.mark.parametrize("key", ["1", "null", "[a]", "true"])
def test_a_key_that_is_not_text_is_refused(tmp_path, key):
    with pytest.raises(InputError, match=r"line 1, column 1: \(top level\): the key .* is not text"):
        read(tmp_path, f"{key}: x\n")


def test_an_alias_bomb_is_refused_before_anything_is_built(tmp_path):
    lines = ['a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for previous, name in zip("abcdefgh", "bcdefghi"):
        lines.append(f"{name}: &{name} [{', '.join([f'*{previous}'] * 9)}]")  # 9^9 values in all
    with pytest.raises(InputError, match=rf"aliases expand the document to more than {MAX_EXPANDED_NODES:,} values"):
        read(tmp_path, "\n".join(lines) + "\n")


def test_a_recursive_alias_is_refused(tmp_path):
    with pytest.raises(InputError, match=r"line 1, column 4: a\[1\]: a recursive alias"):
        read(tmp_path, "a: &x [1, *x]\n")


def test_aliases_give_independent_copies(tmp_path):
    data = read(tmp_path, "Q: &m [[1, 0], [0, 1]]\nR: *m\n")
    data["Q"][0][0] = 10  # as a batch override sets one entry
    assert data["R"] == [[1, 0], [0, 1]]


@pytest.mark.parametrize(
    "written, message",
    [
        ("99999999999999999999", r"the integer 99999999999999999999 is outside the 64-bit range"),
        ("9" * 5000, r"the integer 9{24}\.\.\. \(5000 digits\) is outside the 64-bit range"),
        ("1e999", r"the number 1e999 is beyond the float range"),
        ("!!int abc", r"expected an integer but found 'abc'"),
    ],
)
def test_numbers_out_of_range_are_refused_where_they_are_written(tmp_path, written, message):
    with pytest.raises(InputError, match=r"line 1, column 4: invalid YAML: " + message):
        read(tmp_path, f"a: {written}\n")


def test_merge_keys_are_ordinary_keys(tmp_path):
    assert read(tmp_path, "a: &x {b: 1}\nc: {<<: *x}\n")["c"] == {"<<": {"b": 1}}


@pytest.mark.parametrize(
    "text, message",
    [
        ("a: [1, 2\n", r"line 2, column 1: invalid YAML: expected ',' or ']'"),
        ("a: 1\n---\nb: 2\n", r"invalid YAML: expected a single document in the stream but found another document"),
        ("a: !!python/object:os.system x\n", r"could not determine a constructor"),
        ("a: " + "[" * 3000 + "]" * 3000 + "\n", r"nested (too deeply|more than 64 levels deep)"),
    ],
)
def test_malformed_documents_name_the_file_and_line(tmp_path, text, message):
    with pytest.raises(InputError, match=message) as caught:
        read(tmp_path, text)
    assert str(caught.value).startswith(str(tmp_path / "file.yaml"))


def test_a_file_over_the_size_limit_is_not_read(tmp_path):
    path = tmp_path / "big.yaml"
    with open(path, "wb") as handle:
        handle.truncate(11 * 2**20)
    with pytest.raises(InputError, match=r"big.yaml: the file has 11,534,336 bytes; expected a YAML file of at most 10 MiB"):
        read_yaml(path)
