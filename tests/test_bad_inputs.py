"""Bad input, class by class: text encodings, YAML, options, output paths, and errors that name the right place.

Each class is exercised through the function that handles it for every input of that
kind (many cases, fast), and once per class through the real command line for the exit
code, the location named and the absence of any output directory.
"""

import codecs
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

import pneubend_cli as pb
from pneubend_cli.config.loading import OptionValue, load_config
from pneubend_cli.config.yaml_files import MAX_ALIASES, MAX_EXPANDED_NODES, MAX_YAML_BYTES, parse_yaml
from pneubend_cli.core.csv_columns import read_numeric_columns, read_numeric_table
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.limits import MAX_IDENTIFY_CSV_BYTES, MAX_RUN_TICKS
from pneubend_cli.core.text_files import read_text
from pneubend_cli.references.resolve import export_references, select_references

from conftest import ROOT, pneubend

CONFIG = "seed: 0\nreferences:\n  - kind: sine\n    name: s5\n    duration_s: 0.2\n"
REFERENCE_CSV = "t_s,angle_deg\n0,1\n0.002,1.1\n0.004,1.2\n"
LOG_HEADER = "t_s,ref_deg,angle_deg,err_deg,pressure_kpa\n"
JSON_TEXT = '"op_code"\n'  # JSON, but not a journal record
WAYPOINTS_SEED = "references:\n  - {kind: waypoints, name: w, duration_s: 1, seed: 4294967296}\n"


def write(path: Path, data: str | bytes) -> Path:
    path.write_bytes(data.encode() if isinstance(data, str) else data)
    return path


def nested_aliases(levels: int, fan_out: int = 10) -> str:
    """A 'billion laughs' document: each level a list of `fan_out` aliases of the level below."""
    lines = ["l0: &l0 [" + ",".join(["x"] * fan_out) + "]"]
    for level in range(1, levels + 1):
        lines.append(f"l{level}: &l{level} [" + ",".join([f"*l{level - 1}"] * fan_out) + "]")
    return "\n".join(lines) + "\n"


# --- 1. Encodings: one reader decodes every text input --------------------------------------------


@pytest.mark.parametrize(
    "data, message",
    [
        (CONFIG.encode("utf-16"), r"x.txt:1: thing is UTF-16 text \(byte-order mark at offset 0\); save it as UTF-8"),
        (
            CONFIG.encode("utf-16-be"),
            r"x.txt:1:1: thing is not UTF-8 text: a NUL byte \(binary data\) at byte offset 0",
        ),
        (codecs.BOM_UTF32_LE + "a".encode("utf-32-le"), r"x.txt:1: thing is UTF-32 text"),
        ("seed: 0\n# café\n".encode("latin-1"), r"x.txt:2:6: thing is not UTF-8 text: byte 0xe9, .* byte offset 13"),
        (b"a\nb\nc\x80\n", r"x.txt:3:2: thing is not UTF-8 text: byte 0x80, not valid UTF-8 at byte offset 5"),
        (bytes(range(256)), r"x.txt:1:1: thing is not UTF-8 text: a NUL byte \(binary data\) at byte offset 0"),
        (b"t_s\n1\n\x00\x00", r"x.txt:3:1: .*a NUL byte .* at byte offset 6"),
        ("€".encode()[:2] + b"\n", r"x.txt:1:1: thing is not UTF-8 text: byte 0xe2"),  # a truncated sequence
    ],
    ids=["utf16", "utf16-be-no-bom", "utf32", "latin1", "stray-continuation", "binary", "nul", "truncated"],
)
def test_text_that_is_not_utf8_names_file_line_and_offset(tmp_path, data, message):
    with pytest.raises(InputError, match=message):
        read_text(write(tmp_path / "x.txt", data), "thing")


def test_utf8_bom_is_dropped_and_utf8_kept(tmp_path):
    text = "name: café ✓\n"
    assert read_text(write(tmp_path / "a.txt", codecs.BOM_UTF8 + text.encode()), "thing") == text
    assert read_text(write(tmp_path / "b.txt", text), "thing") == text


def test_non_regular_files_are_refused_before_opening(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)  # opening it would block until a writer came
    for path, message in [
        (Path("/dev/zero"), "not a regular file"),
        (fifo, "not a regular file"),
        (tmp_path, "is a directory; expected a thing file"),
        (tmp_path / "missing.txt", "thing file not found"),
    ]:
        with pytest.raises(InputError, match=f"{re.escape(str(path))}: {message}"):
            read_text(path, "thing")


def test_every_csv_reader_decodes_through_the_one_reader(tmp_path):
    """Reference CSVs, identification CSVs and saved logs: a BOM is accepted, UTF-16 is an error."""
    with_bom = write(tmp_path / "bom.csv", codecs.BOM_UTF8 + REFERENCE_CSV.encode())
    columns, _ = read_numeric_columns(with_bom, ["t_s", "angle_deg"], increasing="t_s")
    assert columns["angle_deg"].tolist() == [1.0, 1.1, 1.2]
    assert read_numeric_table(with_bom, "log").columns.tolist() == ["t_s", "angle_deg"]
    utf16 = write(tmp_path / "u16.csv", REFERENCE_CSV.encode("utf-16"))
    with pytest.raises(InputError, match="u16.csv:1: CSV is UTF-16"):
        read_numeric_columns(utf16, ["t_s"])
    with pytest.raises(InputError, match="u16.csv:1: log is UTF-16"):
        read_numeric_table(utf16, "log")


# --- 2. YAML: duplicate keys, aliases, size ---------------------------------------------------------


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "method: pid\nmethod: ff_static\n",
            r"src:2:1: invalid YAML: duplicate key 'method' at line 2 \(first at line 1\)",
        ),
        ("a:\n  b: 1\n  c: 2\n  b: 3\n", r"src:4:3: .*duplicate key 'b' at line 4 \(first at line 2\)"),
        ("a: {x: 1, x: 2}\n", r"duplicate key 'x' at line 1 \(first at line 1\)"),
        ("a: 1\n'a': 2\n", r"duplicate key 'a' at line 2 \(first at line 1\)"),
        ("- {k: 1}\n- {k: 1, j: 2, k: 3}\n", r"duplicate key 'k' at line 2"),
        ("a: 1\nb:\n  a: 1\nb: 2\n", r"duplicate key 'b' at line 4 \(first at line 2\)"),
    ],
    ids=["top", "nested", "flow", "quoted", "in-list", "section"],
)
def test_duplicate_keys_name_both_lines(text, message):
    with pytest.raises(InputError, match=message):
        parse_yaml(text, "src")


@pytest.mark.parametrize(
    "text, message",
    [
        ("null: 3\n", r"src:1:1: invalid YAML: key 'null' at line 1 is read as null, not as a name"),
        ("a:\n  ~: 1\n", r"src:2:3: .*key '~' at line 2 is read as null"),
        ("a: 1\ntrue: 1\n", r"src:2:1: .*key 'true' at line 2 is read as bool"),
        ("- {1: x}\n", r"key '1' at line 1 is read as int"),
        ("a:\n  b:\n    1.5: x\n", r"src:3:5: .*key '1.5' at line 3 is read as float"),
        ("? [a, b]\n: 1\n", r"src:1:3: .*the key at line 1 is a list, not a name"),
        ("? {a: 1}\n: 1\n", r"the key at line 1 is a mapping, not a name"),
    ],
    ids=["null", "tilde-nested", "bool", "int-in-list", "float-deep", "list", "mapping"],
)
def test_a_key_yaml_reads_as_anything_but_text_is_refused_at_its_line(text, message):
    """Every key the project reads is a name; `null:` would otherwise reach validation as None, at no line."""
    with pytest.raises(InputError, match=message):
        parse_yaml(text, "src")


def test_quoted_keys_that_look_like_other_types_are_names():
    assert parse_yaml("'null': 1\n\"true\": 2\n'1': 3\n", "src").data == {"null": 1, "true": 2, "1": 3}


def test_a_key_in_different_mappings_and_merge_keys_are_no_duplicates():
    document = parse_yaml("base: &b {x: 1, y: 2}\nuse:\n  <<: *b\n  x: 3\nother: {x: 1}\n", "src")
    assert document.data["use"] == {"x": 3, "y": 2}


@pytest.mark.parametrize("levels", [5, 9, 30])
def test_nested_aliases_fail_fast(levels):
    with pytest.raises(InputError, match=f"src: aliases expand the document to more than {MAX_EXPANDED_NODES}"):
        parse_yaml(nested_aliases(levels), "src")


def test_alias_uses_are_bounded_and_modest_aliases_pass():
    assert parse_yaml(nested_aliases(2), "src").data["l2"][9][0] == ["x"] * 10
    many = "a: &a 1\nb: [" + ",".join(["*a"] * (MAX_ALIASES + 1)) + "]\n"
    with pytest.raises(InputError, match=rf"src:2:\d+: invalid YAML: more than {MAX_ALIASES} alias uses"):
        parse_yaml(many, "src")


@pytest.mark.parametrize("text", ["a: &a [1, *a]\n", "a: &a {b: *a}\n", "a: &a\n  - x\n  - *a\n"])
def test_recursive_alias_is_refused(text):
    with pytest.raises(InputError, match=r"src:\d+: nested more than \d+ levels deep \(a recursive alias\?\)"):
        parse_yaml(text, "src")


def test_yaml_file_size_is_bounded(tmp_path):
    path = write(tmp_path / "big.yaml", CONFIG + "#" + "x" * MAX_YAML_BYTES + "\n")
    with pytest.raises(InputError, match=r"big.yaml: config is 4.0 MiB, over the limit of 4.0 MiB for a config"):
        load_config(path)


@pytest.mark.parametrize(
    "text, message",
    [
        ("seed: 0\nname: a\x7fb\n", r"src:2:8: invalid YAML: the character U\+007F is not allowed"),
        ("\x1b[31mseed: 1\n", r"src:1:1: .*U\+001B"),
        ("a: 1\n# \x07 in a comment\n", r"src:2:3: .*U\+0007"),
        ("a: \ufffe\n", r"src:1:4: .*U\+FFFE"),
    ],
    ids=["del", "escape", "bell-in-comment", "non-character"],
)
def test_a_character_yaml_does_not_allow_is_named_at_its_line_and_column(text, message):
    with pytest.raises(InputError, match=message):
        parse_yaml(text, "src")


@pytest.mark.parametrize(
    "text, message",
    [
        ("seed: !!binary MQ==\n", r"src:1:7: invalid YAML: binary data \(!!binary\) is not a config value"),
        ("references:\n  - name: 2024-01-01\n", r"src:2:11: .*a date \(!!timestamp\) is not a config value"),
        ("a: !!set {x, y}\n", r"a set \(!!set\)"),
        ("a: !!omap [{x: 1}]\n", r"an ordered map \(!!omap\)"),
        ("a: !!pairs [{x: 1}]\n", r"a list of pairs \(!!pairs\)"),
    ],
    ids=["binary", "date", "set", "omap", "pairs"],
)
def test_yaml_types_no_config_value_is_are_refused_at_their_line(text, message):
    with pytest.raises(InputError, match=message):
        parse_yaml(text, "src")
    assert parse_yaml("name: '2024-01-01'\n", "src").data == {"name": "2024-01-01"}


def test_a_whole_number_too_long_for_python_is_an_error_at_its_line():
    with pytest.raises(InputError, match=r"src:2:7: invalid YAML: a number of 5000 characters is too long"):
        parse_yaml("a: 1\nseed: " + "9" * 5000 + "\n", "src")


@pytest.mark.parametrize(
    "section, field",
    [("references:\n  - {kind: csv, name: r, path: \"a\\0b.csv\"}\n", "references.0.path"),
     ("controller:\n  inverse_model: {path: \"m\\0.json\"}\n", "controller.inverse_model.path"),
     ("daq:\n  library_path: \"libcaio\\0.so\"\n", "daq.library_path")],
)  # fmt: skip
def test_a_file_name_holding_a_nul_character_is_refused_at_its_line(tmp_path, section, field):
    path = write(tmp_path / "c.yaml", "seed: 0\n" + section)
    with pytest.raises(InputError, match=rf"c.yaml:\d: {field}: a file name cannot hold a NUL character"):
        load_config(path)
    with pytest.raises(InputError, match="a file name cannot hold a NUL character"):
        read_text(tmp_path / "a\0b.csv", "reference CSV")


@pytest.mark.parametrize("index", ["\u00b2", "\uff10", "\u0660", "-0", "+0", " 0"])
def test_a_list_index_in_an_option_is_written_in_ascii_digits(tmp_path, index):
    """`references.²` would crash int(), `references.０` (full-width) would be taken for 0."""
    path = write(tmp_path / "c.yaml", CONFIG)
    with pytest.raises(InputError, match=f"references.{re.escape(index)} is not an index of the list"):
        load_config(path, [f"references.{index}.duration_s=2"])


@pytest.mark.parametrize(
    "params, message",
    [("plant.hysteresis.weights.0: 0.5\nplant.hysteresis.weights: [0.1, 0.2, 0.3, 0.4]\n",
      r"p.yaml: plant.hysteresis.weights.0 is set twice \(plant.hysteresis.weights holds "
      r"plant.hysteresis.weights.0\) \(lines 1 and 2\)"),
     ("controller.outer.kp_kpa_per_deg: 0.3\ncontroller:\n  outer: {kp_kpa_per_deg: 0.2}\n",
      r"controller.outer.kp_kpa_per_deg is set twice \(lines 1 and 3\)"),
     ("controller: {}\n", r"p.yaml:1: controller: an empty section sets nothing"),
     ("seed: 1\ncontroller:\n  outer: {}\n", r"p.yaml:3: controller.outer: an empty section sets nothing")],
    ids=["list-and-element", "section-twice", "empty-section", "empty-nested"],
)  # fmt: skip
def test_a_params_file_sets_each_setting_once_and_never_an_empty_section(tmp_path, params, message):
    """An empty mapping would replace a whole section by its defaults; a parent and its child both set would
    silently lose one of them."""
    path = write(tmp_path / "c.yaml", CONFIG)
    with pytest.raises(InputError, match=message):
        load_config(path, params_files=[write(tmp_path / "p.yaml", params)])


def test_an_option_and_a_set_of_the_same_field_are_refused(tmp_path):
    path = write(tmp_path / "c.yaml", CONFIG)
    with pytest.raises(InputError, match=r"seed is set by both --set seed=1 and --seed 2; set it once"):
        load_config(path, ["seed=1"], options=[OptionValue("--seed", "seed", 2)])
    with pytest.raises(InputError, match=r"--set controller={}: an empty section sets nothing"):
        load_config(path, ["controller={}"])


def test_a_merge_key_given_twice_is_refused():
    with pytest.raises(InputError, match=r"src:4:3: .*merge key '<<' given twice in one mapping \(lines 4 and 5\)"):
        parse_yaml("a: &a {x: 1}\nb: &b {y: 1}\nc:\n  <<: *a\n  <<: *b\n", "src")
    assert parse_yaml("a: &a {x: 1}\nb: &b {y: 1}\nc:\n  <<: [*a, *b]\n", "src").data["c"] == {"x": 1, "y": 1}


# --- 3. Options go through the config's validation ---------------------------------------------------


def test_an_option_is_validated_as_the_field_it_sets(tmp_path):
    path = write(tmp_path / "c.yaml", CONFIG)
    assert load_config(path, options=[OptionValue("--seed", "seed", 7)]).seed == 7
    for value, message in [(-3, "greater than or equal to 0"), (1.5, "valid integer"), ("x", "valid integer")]:
        with pytest.raises(InputError, match=f"--seed {value}: seed: Input should be .*{message}"):
            load_config(path, options=[OptionValue("--seed", "seed", value)])
    with pytest.raises(InputError, match=r"--backend rig: backend: no backend 'rig' is installed"):
        load_config(path, options=[OptionValue("--backend", "backend", "rig")])


# --- 4. Output paths: checked before anything runs ---------------------------------------------------


def test_references_are_written_all_or_none(tmp_path, paper_config):
    from pneubend_cli.references.resolve import build_reference

    dt_s = paper_config.controller.dt_s
    built = [
        build_reference(r, dt_s, 60.0, ROOT / "configs")
        for r in select_references(paper_config.references, ROOT / "configs", None)
    ]
    out = tmp_path / "refs"
    (out / f"{built[1].name}.csv").mkdir(parents=True)  # a directory where a file would go
    with pytest.raises(InputError, match="exists and is not a file; --force overwrites files only"):
        export_references(built, dt_s, out, force=True)
    assert [p.name for p in out.iterdir()] == [f"{built[1].name}.csv"]
    (out / f"{built[1].name}.csv").rmdir()
    write(out / f"{built[0].name}.csv", "old")
    with pytest.raises(InputError, match="already exists; pass --force"):
        export_references(built, dt_s, out, force=False)
    assert (out / f"{built[0].name}.csv").read_text() == "old"
    written = export_references(built, dt_s, out, force=True)
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in written)


def test_a_reference_chosen_twice_runs_once_and_a_name_clash_is_refused(tmp_path, paper_config):
    refs = paper_config.references
    name = refs[0].name
    assert [r.name for r in select_references(refs, ROOT, [name, name])] == [name]
    clash = write(tmp_path / f"{name}.csv", REFERENCE_CSV)
    with pytest.raises(InputError, match=f"two references named '{name}' \\(CSV .*{name}.csv and CSV {clash}\\)"):
        select_references(refs, ROOT, [name, str(clash)])
    other = tmp_path / "sub"
    other.mkdir()
    with pytest.raises(InputError, match="two references named 'r'"):
        select_references(refs, ROOT, [str(write(tmp_path / "r.csv", REFERENCE_CSV)), str(write(other / "r.csv", ""))])
    with pytest.raises(InputError, match="/dev/zero: not a regular file"):
        select_references(refs, ROOT, ["/dev/zero"])
    with pytest.raises(InputError, match="'my ref' is not a valid name"):
        select_references(refs, ROOT, [str(write(tmp_path / "my ref.csv", REFERENCE_CSV))])


# --- 5. Errors name the right place ------------------------------------------------------------------


def test_an_error_names_the_layer_that_set_the_value(tmp_path):
    path = write(tmp_path / "c.yaml", CONFIG + "plant:\n  mechanics:\n    damping_ratio: -2\n")
    fragment = write(tmp_path / "fit.yaml", "plant:\n  mechanics:\n\n    natural_frequency_hz: -1\n")
    with pytest.raises(InputError) as error:
        load_config(path, [], [fragment])
    text = str(error.value)
    assert f"{fragment}:4: plant.mechanics.natural_frequency_hz: Input should be greater than 0" in text
    assert f"{path}:8: plant.mechanics.damping_ratio" in text
    fixed = write(tmp_path / "fix.yaml", "plant:\n  mechanics:\n    damping_ratio: 0.5\n    typo: 1\n")
    with pytest.raises(InputError) as error:
        load_config(path, ["plant.mechanics.damping_ratio=-4"], [fixed])
    text = str(error.value)
    assert f"{fixed}:4: plant.mechanics.typo: Extra inputs are not permitted" in text
    assert "--set plant.mechanics.damping_ratio=-4: plant.mechanics.damping_ratio" in text


@pytest.mark.parametrize(
    "reference, line",
    [
        ("  - {kind: sine, name: s, duration_s: 1, amplitude_deg: 50}\n", 4),
        ("  - kind: triangle\n    name: t\n    duration_s: 5\n    high_deg: 80\n", 4),
        (
            "  - kind: multisine\n    name: m\n    duration_s: 5\n"
            "    components: [{amplitude_deg: 40, frequency_hz: 1}]\n",
            4,
        ),
    ],
    ids=["sine", "triangle", "multisine"],
)
def test_a_generated_reference_out_of_range_names_its_config_line(tmp_path, reference, line):
    path = write(tmp_path / "c.yaml", "seed: 0\nreferences:\n  - {kind: sine, name: ok, duration_s: 1}\n" + reference)
    with pytest.raises(InputError, match=rf"c.yaml:{line}: references.1: reference '\w' \(\w+\): angle .* outside"):
        load_config(path)


@pytest.mark.parametrize(
    "rows, message",
    [
        ("0,1\n0.002,1.1,7\n0.004,1\n", r"x.csv:3: an extra field: 3 field\(s\), the header has 2"),
        ("0,1\n0.002,1.1,\n", r"x.csv:3: an extra field"),
        ("0,1\n0.002\n", r"x.csv:3: no value for angle_deg: 1 field\(s\)"),
        ("0,1\n\n0.004,abc\n", r"x.csv:4: angle_deg='abc' is not a number"),
        ('0,1\n0.002,"1\n.5"\n0.006,x\n', r"x.csv:3: angle_deg='1\\n.5' is not a number"),  # a cell over two lines
        ('0,1\n0.002,"1.5\n"\n0.006,x\n', r"x.csv:5: angle_deg='x' is not a number"),
    ],
    ids=["extra", "trailing-comma", "short", "after-blank-line", "multi-line-cell", "after-multi-line-cell"],
)
def test_csv_rows_are_checked_field_by_field(tmp_path, rows, message):
    with pytest.raises(InputError, match=message):
        read_numeric_columns(write(tmp_path / "x.csv", "t_s,angle_deg\n" + rows), ["t_s", "angle_deg"])


@pytest.mark.parametrize(
    "body, lines",
    [
        ("{rows}", None),  # plain numbers: read at C speed
        ("{rows}\n", None),
        ("{rows}".replace("\n", "\r\n"), None),
        ("{rows}\n\n", None),  # a blank line at the end: read line by line
        ("\n{rows}", [3]),  # a blank line first: every row's line one further down
        ("{rows}".replace(",", " , "), None),
    ],
    ids=["plain", "newline-at-end", "crlf", "blank-at-end", "blank-first", "spaces"],
)
def test_numeric_columns_are_each_cell_as_float_reads_it_on_its_line(tmp_path, body, lines):
    rng = np.random.default_rng(7)
    times = np.cumsum(rng.uniform(1e-4, 1.0, 300))
    angles = rng.normal(0.0, 1.0, 300) * 10.0 ** rng.integers(-300, 300, 300)
    cells = [(repr(float(t)), f"{a:.17g}" if k % 2 else f"{a:.3e}") for k, (t, a) in enumerate(zip(times, angles))]
    rows = "\n".join(f"{t},{a}" for t, a in cells)
    path = write(tmp_path / "x.csv", "t_s,angle_deg\n" + body.format(rows=rows))
    columns, line_numbers = read_numeric_columns(path, ["angle_deg", "t_s"], increasing="t_s")
    assert columns["t_s"].tolist() == [float(t) for t, _ in cells]
    assert columns["angle_deg"].tolist() == [float(a) for _, a in cells]
    first = 2 + (lines[0] - 2 if lines else 0)
    assert line_numbers.tolist() == list(range(first, first + len(cells)))


@pytest.mark.parametrize(
    "rows, message",
    [
        ("0,1\n0.002,007\n", r"x.csv:3: angle_deg: '007': a whole number with a leading zero"),
        ("0,1\n0.002,1e999\n", r"x.csv:3: angle_deg='1e999' is not finite"),
        ("0,1\n0,2\n", r"x.csv:3: t_s=0 is not after the previous 0"),
        ("0,1\n0.002,1.5 2\n", r"x.csv:3: angle_deg='1.5 2' is not a number"),
        ("0,1\n0.002,,\n", r"x.csv:3: an extra field"),
    ],
    ids=["leading-zero", "overflow", "not-increasing", "space-inside", "empty-cells"],
)
def test_plain_looking_rows_that_are_wrong_are_named_at_their_line(tmp_path, rows, message):
    with pytest.raises(InputError, match=message):
        read_numeric_columns(write(tmp_path / "x.csv", "t_s,angle_deg\n" + rows), ["t_s", "angle_deg"], "t_s")


@pytest.mark.parametrize(
    "row, message",
    [
        ("0.002,1,abc,0,5\n", r"log.csv:3: angle_deg='abc' is not a number"),
        ("0.002,1,1,0\n", r"log.csv:3: no value for pressure_kpa"),
        ("0.002,1,1,0,5,9\n", r"log.csv:3: an extra field"),
        ("0.002,1,,0,5\n", r"log.csv:3: angle_deg='' is not a number"),
    ],
    ids=["abc", "short", "extra", "empty-cell"],
)
def test_a_saved_log_names_the_bad_cell(tmp_path, row, message):
    log = write(tmp_path / "log.csv", LOG_HEADER + "0,1,1,0,5\n" + row + "0.004,1,1,0,5\n")
    with pytest.raises(InputError, match=message):
        read_numeric_table(log, "log")


@pytest.mark.parametrize("value", ["1e308", "-1e13", "inf"])
def test_plot_refuses_a_log_value_no_run_writes_naming_its_line(tmp_path, value):
    """A figure's axis cannot span 1e308 (matplotlib overflows); no run logs anything near it."""
    from pneubend_cli.plots.saved import regenerate_figures

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    write(run_dir / "manifest.json", json.dumps({"status": "completed", "method": "pid", "reference": "s5"}))
    write(run_dir / "log.csv", LOG_HEADER + "0,1,1,0,5\n0.002,1,1,0,5\n" + f"0.004,{value},1,0,5\n")
    shown = r"-?(1e\+?\d+|10000000000000.0|inf)"
    with pytest.raises(InputError, match=rf"log.csv:4: ref_deg={shown} is beyond 1e\+12 in magnitude"):
        regenerate_figures([run_dir], ["all"], tmp_path / "figs", "png")


def test_a_saved_log_keeps_nan_cells(tmp_path):
    frame = read_numeric_table(write(tmp_path / "log.csv", LOG_HEADER + "0,1,nan,0,5\n0.002,1,1,0,5\n"), "log")
    assert frame["angle_deg"].isna().tolist() == [True, False]


# --- Through the command line: one refusal of each class, by exit code, location and nothing written ---------------


def cli_cases(tmp: Path) -> list[tuple[list, str]]:
    """(arguments, the location the refusal must name): one case for each class of refusal; the rules of each
    class are tested at their validators above and below."""
    good = write(tmp / "good.yaml", CONFIG)
    fifo = tmp / "fifo.yaml"
    os.mkfifo(fifo)
    afile = write(tmp / "afile.txt", "x")
    return [
        (["run", write(tmp / "u16.yaml", CONFIG.encode("utf-16"))], "u16.yaml:1"),  # encoding
        (["run", write(tmp / "dup.yaml", CONFIG + "controller:\n  method: pid\n  method: ff_static\n")],
         "dup.yaml:8:3"),  # YAML
        (["run", fifo], "fifo.yaml:"),  # no regular file (opening it would block)
        (["run", write(tmp / "esc.yaml", CONFIG + '"x\\nerror: fake\\e[31mRED": 1\n')], "esc.yaml:6"),
        (["run", good, "--plant", write(tmp / "bad.yaml", "plant:\n  valve:\n    bogus: 1\n")],
         "bad.yaml:3: plant.valve.bogus"),  # a config field
        (["run", good, "--seed", "-3"], "--seed -3"),  # an option validated as the field it sets
        (["emulate-rig", good, "--fault", "stuck", "--fault-after-s", "nan", "--shm", tmp / "shm"],
         "--fault-after-s nan"),  # an option that sets no config field
        (["run", good, "-t", write(tmp / "wide.csv", "t_s,angle_deg\n0,1\n0.002," + "1" * 200_000 + "\n")],
         "wide.csv:3"),  # a CSV row
        (["run", good, "-t", ""], "reference ''"),  # a reference chosen
        (["run", good, "--out", afile], "afile.txt"),  # an output directory
        (["plot", afile], "afile.txt"),  # a saved directory read back
        (["tune", good, "-m", "pid", "--trials", "1", "--storage", "journal:" + str(write(tmp / "j.txt", JSON_TEXT))],
         "--storage journal:"),  # a study's storage
        (["robust", good, "-n", "2", "--vary", "plant.valve.neutral_v=normal(\u0665,1)"], "--vary"),  # a variation
        (["run", good, "--bogus"], "--bogus"),  # the command line's own grammar
        (["bogus"], "'bogus'"),
    ]  # fmt: skip


def test_bad_inputs_through_the_command_line(tmp_path):
    """Every case: exit 2 (bad input, which is never a traceback), the location named, no output directory in the
    working directory."""
    work = tmp_path / "work"
    work.mkdir()
    cases = cli_cases(tmp_path)
    results = [pneubend(*args, cwd=work) for args, _ in cases]
    for (args, location), done in zip(cases, results):
        context = f"pneubend {' '.join(map(str, args))}:\n{done.stderr}"
        assert done.returncode == 2, context
        assert location in flattened(done.stderr), context
    assert list(work.iterdir()) == []
    assert "\x1b" not in results[3].stderr  # a control character in the file is shown escaped


def flattened(text: str) -> str:
    """Text without the frame and line breaks of a usage-error box."""
    return " ".join(re.sub("[│╭╮╰╯─]", " ", text).split())


@pytest.mark.skipif(not Path("/sys").is_dir(), reason="needs a directory no one may write in")
def test_an_unwritable_out_fails_before_running(tmp_path):
    """/sys refuses new entries even to root; a read-only directory does the same for any other user."""
    targets = [Path("/sys/pneubend-test-out")]
    if os.geteuid() != 0:
        read_only = tmp_path / "ro"
        read_only.mkdir(mode=0o555)
        targets.append(read_only)
    good = write(tmp_path / "good.yaml", CONFIG)
    for target in targets:
        for args in (["run", good], ["references", good]):
            done = pneubend(*args, "--out", target, cwd=tmp_path)
            assert done.returncode == 2, done.stderr
            assert str(target) in done.stderr, done.stderr
        assert not target.exists() or list(target.iterdir()) == []


@pytest.mark.parametrize(
    "manifest, message",
    [
        (b"\xff\xfe{}", r"manifest.json:1: manifest is UTF-16"),
        (b'{"method": "pid",\n "reference": }', r"manifest.json:2:15: manifest is not valid JSON"),
        (b"[1, 2]", r"manifest.json: manifest is not a JSON object \(got list\)"),
        (
            b'{"status": "completed", "kind": "identify", "axis_labels": {"angel": "x"}}',
            r"axis_labels: Input should be",
        ),
        (b'{"status": "completed", "methods": ["pid"], "runs": ["../elsewhere"]}', r"runs: String should match"),
        (b'{"status": "completed", "method": ["pid"]}', r"method: Input should be a valid string"),
    ],
    ids=["utf16", "bad-json", "not-an-object", "axis-labels", "run-outside", "method-type"],
)
def test_plot_checks_what_it_reads_from_a_manifest(tmp_path, manifest, message):
    from pneubend_cli.plots.saved import regenerate_figures

    write(tmp_path / "manifest.json", manifest)
    write(tmp_path / "log.csv", LOG_HEADER + "0,1,1,0,5\n0.002,1,1,0,5\n")
    with pytest.raises(InputError, match=message):
        regenerate_figures([tmp_path], ["all"], None, "png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv", "manifest.json"]


def test_a_home_relative_out_is_the_home_directory_for_every_writer(tmp_path, monkeypatch):
    """`~/x` quoted past the shell: expanded once, where the output directory is chosen (pandas, which writes
    the tables, would expand it while the log went to a directory named `~`)."""
    from pneubend_cli.core.output_dirs import output_parent

    monkeypatch.setenv("HOME", str(tmp_path))
    assert output_parent("~/runs") == tmp_path / "runs"


@pytest.mark.parametrize("call", ["simulate", "compare"])
def test_a_reference_array_past_the_tick_limit_is_refused_before_it_is_copied(call):
    """50 M ticks (once 19 GB of memory) and 1e11 (once a MemoryError) are InputErrors naming the limit."""
    for ticks in (MAX_RUN_TICKS + 1, 50_000_000, 10**11):
        angles = np.broadcast_to(np.float64(1.0), (ticks,))  # no memory behind it: a copy would be the first
        with pytest.raises(InputError, match=f"{MAX_RUN_TICKS:,} ticks"):
            pb.simulate(reference=angles) if call == "simulate" else pb.compare(references=[angles])


@pytest.mark.parametrize("reference", [[10**400, 1.0], [1.0, -(10**309)]])
def test_a_python_int_beyond_any_float_in_a_reference_is_bad_input(reference):
    with pytest.raises(InputError, match="reference"):
        pb.simulate(reference=reference * 10)


@pytest.mark.parametrize("reading", [True, False, 10**400, "1.0", None, 1j])
@pytest.mark.parametrize("position", [0, 1, 2])
def test_the_controller_refuses_what_is_no_real_number_as_bad_input_and_keeps_its_state(reading, position):
    controller = pb.Controller(method="two_dof")
    reference = pb.Controller(method="two_dof")
    args = [10.0, 9.0, 30.0]
    controller.step(*args), reference.step(*args)
    bad = list(args)
    bad[position] = reading
    with pytest.raises(InputError, match=["ref_deg", "angle_deg", "pressure_kpa"][position]):
        controller.step(*bad)
    assert controller.step(11.0, 9.5, 31.0) == reference.step(11.0, 9.5, 31.0)


def test_an_identification_csv_past_the_sample_limit_is_refused_before_any_fit(tmp_path, monkeypatch):
    limit = 4_000  # the rule at the limit's place, without reading MAX_IDENTIFY_SAMPLES rows
    monkeypatch.setattr("pneubend_cli.experiment.identify.MAX_IDENTIFY_SAMPLES", limit)
    csv = write(tmp_path / "long.csv", "p,a\n" + "0,0\n50,10\n100,20\n50,10\n" * (limit // 4 + 1))
    done = pneubend("identify", "--from-csv", csv, "--input-col", "p", "--output-col", "a", "--out", tmp_path / "o")
    assert done.returncode == 2 and str(csv) in done.stderr and f"{limit:,}" in done.stderr
    assert not (tmp_path / "o").exists()


def test_an_identification_csv_larger_than_any_within_the_limit_is_refused_unread(tmp_path):
    csv = tmp_path / "huge.csv"
    with csv.open("wb") as handle:
        handle.truncate(MAX_IDENTIFY_CSV_BYTES + 1)  # sparse: no disk behind it
    with pytest.raises(InputError, match=f"{MAX_IDENTIFY_CSV_BYTES:,} bytes"):
        pb.identify(from_csv=csv, input_col="p", output_col="a", out=tmp_path / "o")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "config, fragment, location",
    [
        (CONFIG, "plant:\n  \xff: 1\n".encode("latin-1"), "p.yaml:2:3"),
        (CONFIG.replace("seed: 0", "seed: !!int 0.6"), None, "c.yaml:1:7"),
        (WAYPOINTS_SEED, None, "c.yaml:2: references.0.seed"),
        (f"references:\n  - {{kind: sine, name: {'s' * 101}, duration_s: 1}}\n", None, "c.yaml:2: references.0.name"),
    ],
    ids=["fragment-not-utf8", "int-tag-on-a-fraction", "waypoint-seed-past-2**32", "name-past-100-characters"],
)
def test_a_config_is_refused_at_the_file_line_and_field_at_fault(tmp_path, config, fragment, location):
    fragments = [] if fragment is None else [write(tmp_path / "p.yaml", fragment)]
    with pytest.raises(InputError, match=re.escape(location)):
        load_config(write(tmp_path / "c.yaml", config), [], fragments)


def test_a_setting_given_by_a_params_file_and_an_option_names_both(tmp_path):
    params = write(tmp_path / "pa.yaml", "seed: 5\n")
    with pytest.raises(InputError, match=re.escape(f"{params} and --seed 1")):
        load_config(
            write(tmp_path / "c.yaml", CONFIG), options=[OptionValue("--seed", "seed", 1)], params_files=[params]
        )


@pytest.mark.parametrize("study", ["robust", "tune"])
@pytest.mark.parametrize("seed", [-1, 2**32])
def test_a_seed_outside_what_the_samplers_take_is_refused_naming_it(tmp_path, study, seed):
    import pneubend_cli as pb

    budget = {"robust": {"samples": 2}, "tune": {"trials": 1}}[study]
    with pytest.raises(InputError, match=f"{study}: seed={seed}:"):
        getattr(pb, study)(seed=seed, out=tmp_path / "out", **budget)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", ["empty", "no-such-user", "through-a-file", "name-too-long"])
def test_an_output_directory_that_cannot_be_one_is_refused_naming_it(tmp_path, kind):
    from pneubend_cli.core.output_dirs import output_parent

    afile = write(tmp_path / "afile.txt", "x")
    text = {"empty": "", "no-such-user": "~no-such-user-here/x", "through-a-file": str(afile / "sub"),
            "name-too-long": str(tmp_path / ("d" * 300))}[kind]  # fmt: skip
    with pytest.raises(InputError, match=re.escape(f"--out {text!r}" if kind == "empty" else f"--out {text}")):
        output_parent(text, "--out")
    assert sorted(tmp_path.iterdir()) == [afile]


@pytest.mark.parametrize("kind", ["journal-without-file", "journal-a-directory", "in-memory", "journal-a-config",
                                  "journal-a-device"])  # fmt: skip
def test_a_storage_that_cannot_keep_a_study_is_refused_naming_it(tmp_path, kind):
    from pneubend_cli.tuning.study import open_storage

    config = write(tmp_path / "c.yaml", CONFIG)
    url = {"journal-without-file": "journal:", "journal-a-directory": f"journal:{tmp_path}", "in-memory": "sqlite:///",
           "journal-a-config": f"journal:{config}", "journal-a-device": "journal:/dev/null"}[kind]  # fmt: skip
    with pytest.raises(InputError, match=re.escape("--storage ")):
        open_storage(url, tmp_path)
    assert list(tmp_path.iterdir()) == [config] and config.read_text() == CONFIG


def test_a_fault_delay_must_be_a_time_from_zero():
    from pneubend_cli.cli.app import checked_option
    from pneubend_cli.hil.faults import FaultDelay

    assert checked_option("--fault-after-s", 1.5, FaultDelay) == 1.5
    for value in (-5.0, float("nan"), float("inf")):
        with pytest.raises(InputError, match=re.escape(f"--fault-after-s {value!r}")):
            checked_option("--fault-after-s", value, FaultDelay)
