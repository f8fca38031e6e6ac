#!/usr/bin/env python3
"""Generate the scenario-loader fuzz corpus, tests/fuzz/scenarios/ (standard library only).

Usage: scripts/fuzz-corpus.py [--count N] [--seed S] [--out DIR]
       scripts/fuzz-corpus.py --measure ATTMC [--expected FILE] [--run]
       scripts/fuzz-corpus.py --verify ATTMC [--expected FILE]

Without --measure/--verify: writes N (default 300) mutated scenario files, NNN-<mutation>--<target>.toml,
into DIR (default tests/fuzz/scenarios, emptied of *.toml first), deterministically from the seed
and the embedded presets engine/scenarios/thesis-case*.toml (what `attmc scenario show NAME`
prints). Each file starts with a comment naming its mutation and preset, except those whose
mutation is the whole file (empty, BOM, ...). Mutations: numbers replaced by edge values (0, -1,
±1e30, 1e308, 5e-324, nan, ±inf, huge integers) and odd literals, wrong types, arrays
shortened/lengthened/emptied/nested, tables replaced, keys deleted/added/duplicated, mangled
dispersions, edge quaternions and inertias, truncations, flipped bytes, invalid UTF-8, long
strings, deep nesting, and random combinations.

--measure ATTMC runs `ATTMC scenario check` on every file of DIR and writes the exit codes to
--expected (default tests/fuzz/expected.txt); it reports files whose exit code is not 0 or 2 or
whose rejection message names neither a field nor a TOML error. With --run, every accepted file is
also run, `ATTMC run --backend cpu --runs 1 --duration 2 --scenario FILE --out TMP --quiet` (a
fresh temporary directory each), and runs that do not exit 0/2 or write a non-finite statistic
into stats.csv (a row whose count is > 0) are reported. --verify ATTMC checks the files against
--expected and exits 1 on any difference.
"""
import argparse
import copy
import csv
import hashlib
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PRESET_DIR = ROOT / "engine" / "scenarios"
DEFAULT_OUT = ROOT / "tests" / "fuzz" / "scenarios"
DEFAULT_EXPECTED = ROOT / "tests" / "fuzz" / "expected.txt"
DEFAULT_SEED = 20250101
DEFAULT_COUNT = 300

INF = float("inf")
NAN = float("nan")


# ---------------------------------------------------------------------------------------------
# A small TOML writer (tomllib reads, nothing in the standard library writes).


class Raw:
    """A value written verbatim (odd literals, huge integers the writer must not touch)."""

    def __init__(self, text):
        self.text = text


class Inline:
    """A table written inline, `{ ... }`, wherever it stands."""

    def __init__(self, table):
        self.table = table


BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def fmt_key(k):
    return k if BARE_KEY.fullmatch(k) else fmt_str(k)


def fmt_str(s):
    out = ['"']
    for ch in s:
        o = ord(ch)
        if ch == "\\":
            out.append("\\\\")
        elif ch == '"':
            out.append('\\"')
        elif o < 0x20 or o == 0x7F:
            out.append("\\u%04x" % o)
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def fmt_float(x):
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(x)  # always has '.' or 'e': 0.1, 1e+30, 5e-324, -0.0


def is_disp(v):
    return isinstance(v, dict) and "dist" in v


def is_table(v):
    return isinstance(v, dict) and not is_disp(v)


def is_aot(v):
    return isinstance(v, list) and len(v) > 0 and all(is_table(e) for e in v)


def fmt_value(v):
    if isinstance(v, Raw):
        return v.text
    if isinstance(v, Inline):
        v = v.table
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return fmt_float(v)
    if isinstance(v, str):
        return fmt_str(v)
    if isinstance(v, list):
        return "[" + ", ".join(fmt_value(e) for e in v) + "]"
    if isinstance(v, dict):
        if not v:
            return "{}"
        return "{ " + ", ".join(f"{fmt_key(k)} = {fmt_value(e)}" for k, e in v.items()) + " }"
    raise TypeError(type(v))


def dumps(doc):
    lines = []

    def table(t, prefix):
        for k, v in t.items():
            if not is_table(v) and not is_aot(v):
                lines.append(f"{fmt_key(k)} = {fmt_value(v)}")
        for k, v in t.items():
            if is_table(v):
                name = prefix + [fmt_key(k)]
                lines.append("")
                lines.append("[" + ".".join(name) + "]")
                table(v, name)
        for k, v in t.items():
            if is_aot(v):
                name = prefix + [fmt_key(k)]
                for e in v:
                    lines.append("")
                    lines.append("[[" + ".".join(name) + "]]")
                    table(e, name)

    table(doc, [])
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# Paths into a parsed scenario.


def walk(v, path=()):
    yield path, v
    if isinstance(v, dict):
        for k, e in v.items():
            yield from walk(e, path + (k,))
    elif isinstance(v, list):
        for i, e in enumerate(v):
            yield from walk(e, path + (i,))


def get(doc, path):
    for p in path:
        doc = doc[p]
    return doc


def put(doc, path, value):
    get(doc, path[:-1])[path[-1]] = value


def remove(doc, path):
    del get(doc, path[:-1])[path[-1]]


def path_str(path):
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else ("." if s else "") + p
    return s


def is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def nodes(doc, pred):
    return [(p, v) for p, v in walk(doc) if p and pred(p, v)]


def num_paths(doc):
    return [p for p, v in nodes(doc, lambda p, v: is_num(v))]


def float_paths(doc):
    return [p for p, v in nodes(doc, lambda p, v: isinstance(v, float))]


def plain_array_paths(doc):
    return [p for p, v in nodes(doc, lambda p, v: isinstance(v, list) and not is_aot(v))]


def table_paths(doc):
    return [p for p, v in nodes(doc, lambda p, v: is_table(v))]


def key_paths(doc):
    return [p for p, v in nodes(doc, lambda p, v: isinstance(p[-1], str))]


def disp_paths(doc):
    return [p for p, v in nodes(doc, lambda p, v: is_disp(v))]


# Dispersible scalars (docs/scenarios.md, "Dispersions"), as path patterns; {h} a head, {i} an axis.
DISPERSIBLE = [
    "spacecraft.inertia_scale[{i}]",
    "initial.rate_body_lvlh_rad_s[{i}]",
    "torques.gravity_gradient.scale",
    "torques.drag.scale",
    "torques.drag.density_kg_m3",
    "torques.drag.drag_coefficient",
    "torques.drag.area_m2",
    "torques.drag.cp_offset_m[{i}]",
    "torques.solar_pressure.scale",
    "torques.solar_pressure.pressure_n_m2",
    "torques.solar_pressure.area_m2",
    "torques.solar_pressure.reflectance",
    "torques.solar_pressure.cp_offset_m[{i}]",
    "torques.magnetic.scale",
    "torques.magnetic.residual_dipole_a_m2[{i}]",
    "gyro.initial_bias_deg_h[{i}]",
    "gyro.scale_factor_ppm[{i}]",
    "star_tracker.heads[{h}].bias_arcsec[{i}]",
    "star_tracker.heads[{h}].low_frequency_arcsec_3sigma[{i}]",
    "star_tracker.heads[{h}].low_frequency_phase_rad[{i}]",
    "star_tracker.heads[{h}].misalignment_arcsec[{i}]",
]
NONNEG = [
    "torques.gravity_gradient.scale",
    "torques.drag.scale",
    "torques.drag.density_kg_m3",
    "torques.drag.drag_coefficient",
    "torques.drag.area_m2",
    "torques.solar_pressure.scale",
    "torques.solar_pressure.pressure_n_m2",
    "torques.solar_pressure.area_m2",
    "torques.magnetic.scale",
    "star_tracker.heads[{h}].low_frequency_arcsec_3sigma[{i}]",
]
QUATERNIONS = [
    "orbit.q_lvlh_eci_initial",
    "initial.q_body_lvlh",
    "control.q_desired_lvlh",
    "estimators.initial_q_body_lvlh",
    "star_tracker.heads[{h}].mount_q_sensor_body",
]


def parse_path(s):
    out = []
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", s):
        out.append(int(part[1:-1]) if part.startswith("[") else part)
    return tuple(out)


def expand(rng, doc, pattern):
    heads = len(doc.get("star_tracker", {}).get("heads", [])) or 1
    return parse_path(pattern.format(h=rng.randrange(heads), i=rng.randrange(3)))


# ---------------------------------------------------------------------------------------------
# Mutations. Each takes (rng, preset) and returns (target, payload): payload a dict (written with
# dumps), a str or bytes (written as is); target names what was changed for the file name.
# `bare` mutations get no header comment (the whole file is the mutation).


EDGE_NUMBERS = [
    ("zero", 0),
    ("neg1", -1),
    ("1e30", 1e30),
    ("neg1e30", -1e30),
    ("1e308", 1e308),
    ("5e-324", 5e-324),
    ("nan", NAN),
    ("inf", INF),
    ("neginf", -INF),
    ("negzero", -0.0),
]
HUGE_INTS = [("2p63", 2**63), ("2p64", 2**64), ("neg2p63m1", -(2**63) - 1), ("2p63m1", 2**63 - 1)]
ODD_LITERALS = [
    ("1e400", "1e400"),
    ("1e-400", "1e-400"),
    ("plusinf", "+inf"),
    ("negnan", "-nan"),
    ("hex", "0x10"),
    ("octal", "0o17"),
    ("underscore", "1_000.0"),
    ("trailing-dot", "1."),
    ("leading-dot", ".5"),
    ("leading-zero", "0400"),
    ("bad-exp", "1e"),
    ("double-underscore", "1__0"),
    ("infinity", "Infinity"),
    ("NaN", "NaN"),
    ("long-digits", "1" * 4000 + ".0"),
    ("long-fraction", "0." + "3" * 4000),
    ("date", "1979-05-27T07:32:00Z"),
]
UNKNOWN_KEYS = ["altitude_m", "enable", "Dist", "x", "seed", "extra", "scale_", "type", "value2", "dt"]


class Preset:
    def __init__(self, name, text):
        self.name = name
        self.text = text
        self.doc = tomllib.loads(text)

    def doc_copy(self):
        return copy.deepcopy(self.doc)


def pick(rng, table, v):
    return table[v] if v is not None else rng.choice(table)


def m_edge_number(rng, p, v=None):
    label, value = pick(rng, EDGE_NUMBERS, v)
    doc = p.doc_copy()
    path = rng.choice(num_paths(doc))
    old = get(doc, path)
    if isinstance(old, float) and isinstance(value, int):
        value = float(value)
    put(doc, path, value)
    return f"num-{label}", path, doc


def m_huge_int(rng, p, v=None):
    label, value = pick(rng, HUGE_INTS, v)
    doc = p.doc_copy()
    paths = num_paths(doc)
    ints = [q for q in paths if isinstance(get(doc, q), int)]
    path = rng.choice(ints) if ints and rng.random() < 0.4 else rng.choice(paths)
    put(doc, path, value)
    return f"int-{label}", path, doc


def m_odd_literal(rng, p, v=None):
    label, text = pick(rng, ODD_LITERALS, v)
    doc = p.doc_copy()
    path = rng.choice(num_paths(doc))
    put(doc, path, Raw(text))
    return f"literal-{label}", path, doc


def m_float_for_int(rng, p):
    doc = p.doc_copy()
    ints = [q for q in num_paths(doc) if isinstance(get(doc, q), int)]
    path = rng.choice(ints)
    value = rng.choice([float(get(doc, path)), 2.5, -1.0, 1e10, 0.5, NAN])
    put(doc, path, value)
    return "float-for-int", path, doc


def m_int_for_float(rng, p):
    doc = p.doc_copy()
    path = rng.choice(float_paths(doc))
    old = get(doc, path)
    put(doc, path, int(old) if math.isfinite(old) else 1)
    return "int-for-float", path, doc


def m_str_for_num(rng, p):
    doc = p.doc_copy()
    path = rng.choice(num_paths(doc))
    put(doc, path, rng.choice([repr(get(doc, path)), "", "abc", "nan", "1e3", " 1.0"]))
    return "str-for-num", path, doc


def m_bool_for_num(rng, p):
    doc = p.doc_copy()
    path = rng.choice(num_paths(doc))
    put(doc, path, rng.choice([True, False]))
    return "bool-for-num", path, doc


def bool_paths(doc):
    return [q for q, v in nodes(doc, lambda q, v: isinstance(v, bool))]


def m_str_for_bool(rng, p):
    doc = p.doc_copy()
    path = rng.choice(bool_paths(doc))
    put(doc, path, rng.choice(["true", "false", "yes", "", "on"]))
    return "str-for-bool", path, doc


def m_num_for_bool(rng, p):
    doc = p.doc_copy()
    path = rng.choice(bool_paths(doc))
    put(doc, path, rng.choice([0, 1, 1.0, -1]))
    return "num-for-bool", path, doc


def str_paths(doc):
    return [q for q, v in nodes(doc, lambda q, v: isinstance(v, str))]


def m_num_for_str(rng, p):
    doc = p.doc_copy()
    path = rng.choice(str_paths(doc))
    put(doc, path, rng.choice([0, 1.5, True, [], Inline({})]))
    return "num-for-str", path, doc


def m_bad_string(rng, p):
    doc = p.doc_copy()
    path = rng.choice(str_paths(doc))
    old = get(doc, path)
    put(doc, path, rng.choice(["", " ", old.upper(), old + " ", "\t", "x\u0000y", "truth\n", "\u00e9\u2603"]))
    return "bad-string", path, doc


def m_array_short(rng, p):
    doc = p.doc_copy()
    path = rng.choice([q for q in plain_array_paths(doc) if len(get(doc, q)) > 1])
    arr = get(doc, path)
    put(doc, path, arr[: rng.randrange(1, len(arr))])
    return "array-short", path, doc


def m_array_long(rng, p):
    doc = p.doc_copy()
    path = rng.choice([q for q in plain_array_paths(doc) if len(get(doc, q)) > 0])
    arr = get(doc, path)
    extra = rng.choice([1, 1, 2, 5, 100])
    put(doc, path, arr + [copy.deepcopy(arr[-1]) for _ in range(extra)])
    return f"array-long{extra}", path, doc


def m_array_empty(rng, p):
    doc = p.doc_copy()
    path = rng.choice(plain_array_paths(doc))
    put(doc, path, [])
    return "array-empty", path, doc


def m_array_nested(rng, p):
    doc = p.doc_copy()
    path = rng.choice([q for q in plain_array_paths(doc) if len(get(doc, q)) > 0])
    arr = get(doc, path)
    if rng.random() < 0.5:
        put(doc, path, [arr])
        return "array-wrapped", path, doc
    i = rng.randrange(len(arr))
    arr[i] = [arr[i]]
    return "array-element-nested", path + (i,), doc


def m_array_mixed(rng, p):
    doc = p.doc_copy()
    path = rng.choice([q for q in plain_array_paths(doc) if len(get(doc, q)) > 0])
    arr = get(doc, path)
    i = rng.randrange(len(arr))
    arr[i] = rng.choice(["1.0", True, Inline({}), Raw("[]")])
    return "array-mixed", path + (i,), doc


def m_array_to_scalar(rng, p):
    doc = p.doc_copy()
    path = rng.choice(plain_array_paths(doc))
    arr = get(doc, path)
    put(doc, path, copy.deepcopy(arr[0]) if arr and rng.random() < 0.7 else 1.0)
    return "array-to-scalar", path, doc


def m_scalar_to_array(rng, p):
    doc = p.doc_copy()
    path = rng.choice([q for q, v in nodes(doc, lambda q, v: not isinstance(v, (list, dict)))])
    v = get(doc, path)
    put(doc, path, rng.choice([[v], [v, v], [[v]]]))
    return "scalar-to-array", path, doc


def m_table_to_scalar(rng, p):
    doc = p.doc_copy()
    path = rng.choice(table_paths(doc) + disp_paths(doc))
    put(doc, path, rng.choice([5, 1.0, "x", True, [], Raw("[1, 2]")]))
    return "table-to-scalar", path, doc


def m_table_empty(rng, p):
    doc = p.doc_copy()
    path = rng.choice(table_paths(doc))
    put(doc, path, {})
    return "table-emptied", path, doc


def m_scalar_to_table(rng, p):
    doc = p.doc_copy()
    path = rng.choice([q for q, v in nodes(doc, lambda q, v: not isinstance(v, (list, dict)))])
    v = get(doc, path)
    put(doc, path, rng.choice([Inline({}), Inline({"value": v}), Inline({"dist": "fixed", "value": v})]))
    return "scalar-to-table", path, doc


def m_key_delete(rng, p):
    doc = p.doc_copy()
    path = rng.choice(key_paths(doc))
    remove(doc, path)
    return "key-deleted", path, doc


def m_key_unknown(rng, p):
    doc = p.doc_copy()
    where = rng.choice([()] + table_paths(doc) + disp_paths(doc))
    key = rng.choice(UNKNOWN_KEYS)
    t = get(doc, where)
    t[key] = rng.choice([1.0, 0, "x", True, [1.0]])
    return "key-unknown", where + (key,), doc


def m_key_case(rng, p):
    doc = p.doc_copy()
    path = rng.choice(key_paths(doc))
    parent = get(doc, path[:-1])
    renamed = {}
    for k, v in parent.items():
        renamed[k.upper() if k == path[-1] else k] = v
    parent.clear()
    parent.update(renamed)
    return "key-uppercased", path, doc


def m_key_typo(rng, p):
    doc = p.doc_copy()
    path = rng.choice(key_paths(doc))
    k = path[-1]
    i = rng.randrange(len(k))
    typo = k[:i] + k[i + 1 :] if len(k) > 1 and rng.random() < 0.5 else k + "s"
    parent = get(doc, path[:-1])
    items = [(typo if kk == k else kk, v) for kk, v in parent.items()]
    parent.clear()
    parent.update(items)
    return "key-typo", path, doc


KEY_LINE = re.compile(r"^([A-Za-z0-9_-]+) = ")


def m_key_dup(rng, p):
    text = dumps(p.doc)
    lines = text.split("\n")
    candidates = [i for i, l in enumerate(lines) if KEY_LINE.match(l)]
    i = rng.choice(candidates)
    key = KEY_LINE.match(lines[i]).group(1)
    other = rng.choice(["1.0", "0", '"x"', "true"])
    dup = lines[i] if rng.random() < 0.5 else f"{key} = {other}"
    lines.insert(i + 1 + rng.randrange(2), dup)
    return "key-duplicated", key, "\n".join(lines)


def m_inline_key_dup(rng, p):
    text = dumps(p.doc)
    spots = [m.start() for m in re.finditer(r"\{ dist = ", text)]
    at = rng.choice(spots)
    dup = rng.choice(['dist = "normal", ', 'dist = "uniform", ', 'mean = 1.0, '])
    text = text[: at + 2] + dup + text[at + 2 :]
    return "inline-key-duplicated", dup.split(" ")[0], text


def m_table_dup(rng, p):
    text = dumps(p.doc)
    headers = re.findall(r"^\[([a-z_.]+)\]$", text, re.M)
    h = rng.choice(headers)
    tail = rng.choice(["", "x = 1.0\n"])
    return "table-duplicated", h, text + f"\n[{h}]\n{tail}"


def m_dotted_conflict(rng, p):
    doc = p.doc_copy()
    path = rng.choice([q for q in key_paths(doc) if len(q) >= 2 and all(isinstance(e, str) for e in q)])
    text = dumps(doc)
    line = f"{'.'.join(path)} = {fmt_value(get(doc, path))}\n"
    return "dotted-key-conflict", path, line + text


def m_heads_count(rng, p):
    doc = p.doc_copy()
    heads = doc["star_tracker"]["heads"]
    n = rng.choice([0, 3, 4, 20])
    new = [copy.deepcopy(heads[i % len(heads)]) for i in range(n)]
    for i, h in enumerate(new):
        h["name"] = f"STR{i + 1}"
    doc["star_tracker"]["heads"] = new
    return f"heads-{n}", ("star_tracker", "heads"), doc


def m_truncate(rng, p):
    data = p.text.encode()
    at = rng.randrange(1, len(data))
    return "truncated", f"{p.name}-at{at}", data[:at]


def m_truncate_utf8(rng, p):
    data = p.text.encode()
    spots = [i for i, b in enumerate(data) if b >= 0xC0]  # lead bytes of multi-byte characters
    at = rng.choice(spots) + 1
    return "truncated-mid-utf8", f"{p.name}-at{at}", data[:at]


def m_byte_flip(rng, p):
    data = bytearray(p.text.encode())
    n = rng.choice([1, 1, 2, 4, 16])
    at = []
    for _ in range(n):
        i = rng.randrange(len(data))
        data[i] ^= 1 << rng.randrange(8)
        at.append(i)
    return f"bytes-flipped{n}", f"{p.name}-at{min(at)}", bytes(data)


def m_byte_random(rng, p):
    data = bytearray(p.text.encode())
    n = rng.choice([1, 3, 8])
    at = []
    for _ in range(n):
        i = rng.randrange(len(data))
        data[i] = rng.randrange(256)
        at.append(i)
    return f"bytes-randomised{n}", f"{p.name}-at{min(at)}", bytes(data)


def m_invalid_utf8(rng, p):
    data = dumps(p.doc).encode()
    bad_label, bad = rng.choice(
        [
            ("ff", b"\xff"),
            ("fe-ff", b"\xfe\xff"),
            ("lone-continuation", b"\x80"),
            ("overlong-slash", b"\xc0\xaf"),
            ("surrogate", b"\xed\xa0\x80"),
            ("above-max", b"\xf4\x90\x80\x80"),
            ("cut-sequence", b"\xe2\x82"),
        ]
    )
    where = rng.choice(["string", "comment", "key", "value"])
    if where == "string":
        i = data.index(b'name = "') + len(b'name = "')
    elif where == "comment":
        data = b"# comment " + data
        i = len(b"# comment ")
    elif where == "key":
        i = data.index(b"dt_s")
    else:
        i = data.index(b"dt_s = ") + len(b"dt_s = ")
    return f"invalid-utf8-{bad_label}", f"in-{where}", data[:i] + bad + data[i:]


def m_nul_byte(rng, p):
    data = dumps(p.doc).encode()
    i = rng.randrange(len(data))
    return "nul-byte", f"{p.name}-at{i}", data[:i] + b"\x00" + data[i:]


BARE_KINDS = ["empty", "newline", "whitespace", "bom-only", "comments-only", "nul-only", "ff-only", "bom-preset", "crlf-preset", "bare-cr", "utf16-preset"]


def m_bare_file(rng, p, v=None):
    kind = pick(rng, BARE_KINDS, v)
    if kind == "empty":
        data = b""
    elif kind == "newline":
        data = b"\n"
    elif kind == "whitespace":
        data = b" \t\n\n  \n"
    elif kind == "bom-only":
        data = b"\xef\xbb\xbf"
    elif kind == "comments-only":
        data = "".join(l + "\n" for l in p.text.splitlines() if l.startswith("#")).encode()
    elif kind == "nul-only":
        data = b"\x00" * 64
    elif kind == "ff-only":
        data = b"\xff" * 64
    elif kind == "bom-preset":
        data = b"\xef\xbb\xbf" + p.text.encode()
    elif kind == "crlf-preset":
        data = p.text.replace("\n", "\r\n").encode()
    elif kind == "bare-cr":
        data = p.text.replace("\n", "\r", 3).encode()
    else:
        data = p.text.encode("utf-16")
    return f"file-{kind}", p.name if "preset" in kind or kind == "bare-cr" else "", data


m_bare_file.bare = True


def m_long_string(rng, p):
    doc = p.doc_copy()
    free = [("name",), ("description",), ("star_tracker", "heads", 0, "name")]
    path = rng.choice(free) if rng.random() < 0.6 else rng.choice(str_paths(doc))
    n = rng.choice([4096, 32768])
    put(doc, path, rng.choice(["x", "\u00e9", "\\"]) * n)
    return f"long-string{n}", path, doc


def m_long_key(rng, p):
    doc = p.doc_copy()
    where = rng.choice([()] + table_paths(doc))
    get(doc, where)["k" * 4096] = 1.0
    return "long-key", where, doc


def m_long_array(rng, p):
    doc = p.doc_copy()
    path = rng.choice(plain_array_paths(doc))
    put(doc, path, [0.0] * 5000)
    return "long-array5000", path, doc


ARRAY_DEPTHS = [64, 129, 1000, 20000]
TABLE_DEPTHS = [64, 129, 1000, 10000]


def m_deep_array(rng, p, v=None):
    doc = p.doc_copy()
    depth = pick(rng, ARRAY_DEPTHS, v)
    path = rng.choice(num_paths(doc) + [("deep",)])
    put(doc, path, Raw("[" * depth + "1.0" + "]" * depth))
    return f"deep-array{depth}", path, doc


def m_deep_inline_table(rng, p, v=None):
    doc = p.doc_copy()
    depth = pick(rng, TABLE_DEPTHS, v)
    path = rng.choice(num_paths(doc) + [("deep",)])
    put(doc, path, Raw("{ a = " * depth + "1.0" + " }" * depth))
    return f"deep-inline-table{depth}", path, doc


def m_deep_header(rng, p):
    depth = rng.choice([64, 1000, 5000])
    text = dumps(p.doc) + "\n[" + ".".join(["a"] * depth) + "]\nx = 1\n"
    return f"deep-table-header{depth}", "", text


def m_multi(rng, p):
    """Two to five value mutations on one file."""
    doc = p.doc_copy()
    n = rng.randrange(2, 6)
    for _ in range(n):
        path = rng.choice(num_paths(doc))
        label, value = rng.choice(EDGE_NUMBERS + HUGE_INTS)
        put(doc, path, value)
    return f"multi{n}", "", doc


def m_scaled(rng, p):
    """A plausible number scaled by 10^[-6, 6]: mostly accepted, exercises the run."""
    doc = p.doc_copy()
    path = rng.choice(float_paths(doc))
    exp = rng.randrange(-6, 7)
    put(doc, path, get(doc, path) * 10.0**exp if get(doc, path) != 0 else 10.0**exp)
    return f"scaled-e{exp}", path, doc


DISP_VARIANTS = [
    ("normal-no-std", {"dist": "normal", "mean": 0.0}),
    ("normal-no-mean", {"dist": "normal", "std": 1.0}),
    ("normal-std-and-3sigma", {"dist": "normal", "mean": 0.0, "std": 1.0, "three_sigma": 3.0}),
    ("normal-neg-std", {"dist": "normal", "mean": 0.0, "std": -1.0}),
    ("normal-nan-std", {"dist": "normal", "mean": 0.0, "std": NAN}),
    ("normal-inf-std", {"dist": "normal", "mean": 0.0, "std": INF}),
    ("normal-nan-mean", {"dist": "normal", "mean": NAN, "std": 1.0}),
    ("normal-inf-mean", {"dist": "normal", "mean": -INF, "std": 1.0}),
    ("normal-huge-std", {"dist": "normal", "mean": 0.0, "std": 1e308}),
    ("normal-huge-mean", {"dist": "normal", "mean": 1e308, "std": 1e308}),
    ("normal-neg-3sigma", {"dist": "normal", "mean": 0.0, "three_sigma": -3.0}),
    ("normal-zero-std", {"dist": "normal", "mean": 1.0, "std": 0.0}),
    ("normal-str-std", {"dist": "normal", "mean": 0.0, "std": "1"}),
    ("normal-bool-mean", {"dist": "normal", "mean": True, "std": 1.0}),
    ("uniform-min-gt-max", {"dist": "uniform", "min": 1.0, "max": 0.0}),
    ("uniform-equal", {"dist": "uniform", "min": 0.5, "max": 0.5}),
    ("uniform-nan", {"dist": "uniform", "min": NAN, "max": 1.0}),
    ("uniform-inf", {"dist": "uniform", "min": 0.0, "max": INF}),
    ("uniform-no-max", {"dist": "uniform", "min": 0.0}),
    ("uniform-huge", {"dist": "uniform", "min": -1e308, "max": 1e308}),
    ("uniform-with-mean", {"dist": "uniform", "min": 0.0, "max": 1.0, "mean": 0.5}),
    ("fixed-no-value", {"dist": "fixed"}),
    ("fixed-extra", {"dist": "fixed", "value": 1.0, "std": 0.0}),
    ("fixed-nan", {"dist": "fixed", "value": NAN}),
    ("fixed-huge", {"dist": "fixed", "value": 1e308}),
    ("dist-unknown", {"dist": "gaussian", "mean": 0.0, "std": 1.0}),
    ("dist-capitalised", {"dist": "Normal", "mean": 0.0, "std": 1.0}),
    ("dist-empty", {"dist": "", "mean": 0.0, "std": 1.0}),
    ("dist-number", {"dist": 5, "mean": 0.0, "std": 1.0}),
    ("dist-array", {"dist": ["normal"], "mean": 0.0, "std": 1.0}),
    ("dist-attitude-on-scalar", {"dist": "uniform_attitude"}),
    ("no-dist", Inline({"mean": 0.0, "std": 1.0})),
    ("empty", Inline({})),
    ("extra-key", {"dist": "normal", "mean": 0.0, "std": 1.0, "seed": 7}),
]


def m_disp(rng, p, v=None):
    label, decl = pick(rng, DISP_VARIANTS, v)
    doc = p.doc_copy()
    path = expand(rng, doc, rng.choice(DISPERSIBLE))
    put(doc, path, copy.deepcopy(decl))
    return f"disp-{label}", path, doc


DISP_RANGE = [
    ("nonneg-normal-below", "NONNEG", {"dist": "normal", "mean": 1.0, "std": 0.2}),
    ("nonneg-normal-at-bound", "NONNEG", {"dist": "normal", "mean": 1.2, "std": 0.2}),
    ("nonneg-uniform-neg", "NONNEG", {"dist": "uniform", "min": -0.1, "max": 1.0}),
    ("nonneg-uniform-zero", "NONNEG", {"dist": "uniform", "min": 0.0, "max": 1.0}),
    ("nonneg-fixed-neg", "NONNEG", {"dist": "fixed", "value": -1e-300}),
    ("nonneg-negzero", "NONNEG", -0.0),
    ("reflectance-normal-outside", "torques.solar_pressure.reflectance", {"dist": "normal", "mean": 0.5, "std": 0.1}),
    ("reflectance-normal-inside", "torques.solar_pressure.reflectance", {"dist": "normal", "mean": 0.5, "std": 0.05}),
    ("reflectance-uniform-above", "torques.solar_pressure.reflectance", {"dist": "uniform", "min": 0.5, "max": 1.5}),
    ("reflectance-above", "torques.solar_pressure.reflectance", 1.0000001),
    ("inertia-scale-normal-wide", "spacecraft.inertia_scale[{i}]", {"dist": "normal", "mean": 1.0, "std": 1.0}),
    ("inertia-scale-uniform-zero", "spacecraft.inertia_scale[{i}]", {"dist": "uniform", "min": 0.0, "max": 1.0}),
    ("inertia-scale-zero", "spacecraft.inertia_scale[{i}]", 0.0),
    ("inertia-scale-tiny", "spacecraft.inertia_scale[{i}]", 5e-324),
    ("inertia-scale-huge", "spacecraft.inertia_scale[{i}]", 1e308),
]


def m_disp_range(rng, p, v=None):
    """Declarations at and beyond the bounds of the non-negative and [0, 1] fields."""
    doc = p.doc_copy()
    label, pattern, decl = pick(rng, DISP_RANGE, v)
    if pattern == "NONNEG":
        pattern = rng.choice(NONNEG)
    path = expand(rng, doc, pattern)
    put(doc, path, copy.deepcopy(decl))
    return f"disp-{label}", path, doc


def m_disp_misplaced(rng, p):
    doc = p.doc_copy()
    decl = {"dist": "normal", "mean": 1.0, "std": 0.1}
    label, path = rng.choice(
        [
            ("on-plain-field", rng.choice(["orbit.altitude_km", "dt_s", "duration_s", "control.damping_ratio", "estimators.smo.substeps", "star_tracker.noise_rates_deg_s[0]", "orbit.q_lvlh_eci_initial[0]", "spacecraft.inertia_kg_m2[0][0]"])),
            ("whole-array", rng.choice(["spacecraft.inertia_scale", "initial.rate_body_lvlh_rad_s", "gyro.initial_bias_deg_h", "torques.drag.cp_offset_m"])),
            ("quaternion-element", "initial.q_body_lvlh[0]"),
        ]
    )
    put(doc, parse_path(path), decl)
    return f"disp-{label}", parse_path(path), doc


ATTITUDE_VARIANTS = [
    ("uniform", {"dist": "uniform_attitude"}),
    ("uniform-extra-key", {"dist": "uniform_attitude", "mean": [1.0, 0.0, 0.0, 0.0]}),
    ("perturbed", {"dist": "perturbed", "mean": [1.0, 0.0, 0.0, 0.0], "std_deg": [1.0, 1.0, 1.0]}),
    ("perturbed-std-short", {"dist": "perturbed", "mean": [1.0, 0.0, 0.0, 0.0], "std_deg": [1.0, 1.0]}),
    ("perturbed-std-neg", {"dist": "perturbed", "mean": [1.0, 0.0, 0.0, 0.0], "std_deg": [1.0, -1.0, 1.0]}),
    ("perturbed-std-nan", {"dist": "perturbed", "mean": [1.0, 0.0, 0.0, 0.0], "std_deg": [NAN, 1.0, 1.0]}),
    ("perturbed-std-huge", {"dist": "perturbed", "mean": [1.0, 0.0, 0.0, 0.0], "std_deg": [1e308, 1e308, 1e308]}),
    ("perturbed-mean-zero", {"dist": "perturbed", "mean": [0.0, 0.0, 0.0, 0.0], "std_deg": [1.0, 1.0, 1.0]}),
    ("perturbed-mean-tiny", {"dist": "perturbed", "mean": [5e-324, 0.0, 0.0, 0.0], "std_deg": [1.0, 1.0, 1.0]}),
    ("perturbed-mean-3", {"dist": "perturbed", "mean": [1.0, 0.0, 0.0], "std_deg": [1.0, 1.0, 1.0]}),
    ("perturbed-no-mean", {"dist": "perturbed", "std_deg": [1.0, 1.0, 1.0]}),
    ("perturbed-scalar-std", {"dist": "perturbed", "mean": [1.0, 0.0, 0.0, 0.0], "std_deg": 1.0}),
    ("normal", {"dist": "normal", "mean": 0.0, "std": 1.0}),
    ("per-element", [{"dist": "normal", "mean": 0.0, "std": 1.0}] * 4),
]


def m_attitude(rng, p, v=None):
    label, decl = pick(rng, ATTITUDE_VARIANTS, v)
    doc = p.doc_copy()
    path = ("initial", "q_body_lvlh")
    put(doc, path, copy.deepcopy(decl))
    return f"attitude-{label}", path, doc


QUAT_VALUES = [
    ("zero", [0.0, 0.0, 0.0, 0.0]),
    ("negzero", [-0.0, -0.0, -0.0, -0.0]),
    ("denormal", [5e-324, 5e-324, 5e-324, 5e-324]),
    ("tiny", [1e-200, 0.0, 0.0, 0.0]),
    ("huge", [1e308, 1e308, 1e308, 1e308]),
    ("nan", [NAN, 0.0, 0.0, 1.0]),
    ("inf", [INF, 0.0, 0.0, 0.0]),
    ("unnormalised", [2.0, 0.0, 0.0, 0.0]),
    ("negative", [-1.0, 0.0, 0.0, 0.0]),
]


def m_quaternion(rng, p, v=None):
    label, value = pick(rng, QUAT_VALUES, v)
    doc = p.doc_copy()
    path = expand(rng, doc, rng.choice(QUATERNIONS))
    put(doc, path, list(value))
    return f"quat-{label}", path, doc


DIRECTIONS = [
    ("zero", [0.0, 0.0, 0.0]),
    ("denormal", [5e-324, 5e-324, 5e-324]),
    ("tiny", [1e-200, 0.0, 0.0]),
    ("huge", [1e308, 1e308, 1e308]),
    ("inf", [INF, 0.0, 0.0]),
]


def m_direction(rng, p, v=None):
    label, value = pick(rng, DIRECTIONS, v)
    doc = p.doc_copy()
    path = ("torques", "solar_pressure", "sun_direction_eci")
    put(doc, path, value)
    return f"sun-{label}", path, doc


INERTIAS = [
    ("asymmetric", [[3000.0, 10.0, 0.0], [0.0, 21000.0, 0.0], [0.0, 0.0, 20000.0]]),
    ("not-posdef", [[3000.0, 0.0, 0.0], [0.0, -21000.0, 0.0], [0.0, 0.0, 20000.0]]),
    ("triangle", [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 3.0]]),
    ("zero", [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
    ("tiny", [[1e-200, 0.0, 0.0], [0.0, 1e-200, 0.0], [0.0, 0.0, 1e-200]]),
    ("denormal", [[5e-324, 0.0, 0.0], [0.0, 5e-324, 0.0], [0.0, 0.0, 5e-324]]),
    ("huge", [[1e308, 0.0, 0.0], [0.0, 1e308, 0.0], [0.0, 0.0, 1e308]]),
    ("2x2", [[3000.0, 0.0], [0.0, 21000.0]]),
    ("3x4", [[3000.0, 0.0, 0.0, 0.0], [0.0, 21000.0, 0.0, 0.0], [0.0, 0.0, 20000.0, 0.0]]),
    ("flat9", [3000.0, 0.0, 0.0, 0.0, 21000.0, 0.0, 0.0, 0.0, 20000.0]),
    ("ragged", [[3000.0, 0.0, 0.0], [0.0, 21000.0], [0.0, 0.0, 20000.0]]),
    ("dispersed", [[{"dist": "normal", "mean": 3000.0, "std": 1.0}, 0.0, 0.0], [0.0, 21000.0, 0.0], [0.0, 0.0, 20000.0]]),
]


def m_inertia(rng, p, v=None):
    label, value = pick(rng, INERTIAS, v)
    doc = p.doc_copy()
    path = ("spacecraft", "inertia_kg_m2")
    put(doc, path, copy.deepcopy(value))
    return f"inertia-{label}", path, doc


TIMING = [
    ("dt-eq-duration", {"dt_s": 3600.0, "log_interval_s": 3600.0, "gyro.rate_hz": 1.0 / 3600.0, "star_tracker.rate_hz": 1.0 / 3600.0}),
    ("dt-gt-duration", {"dt_s": 7200.0}),
    ("dt-tiny", {"dt_s": 1e-9}),
    ("dt-max-steps", {"dt_s": 3600.0 / (2**32 - 2), "log_interval_s": 3600.0, "gyro.rate_hz": 1.0 / 3600.0, "star_tracker.rate_hz": 1.0 / 3600.0}),
    ("dt-over-max-steps", {"dt_s": 3600.0 / (2**32 - 1), "log_interval_s": 3600.0, "gyro.rate_hz": 1.0 / 3600.0, "star_tracker.rate_hz": 1.0 / 3600.0}),
    ("log-not-multiple", {"log_interval_s": 0.15}),
    ("log-gt-duration", {"log_interval_s": 7200.0}),
    ("log-eq-duration", {"log_interval_s": 3600.0}),
    ("log-eq-dt", {"log_interval_s": 0.1}),
    ("duration-not-multiple", {"duration_s": 3600.05}),
    ("duration-tiny", {"duration_s": 0.1, "log_interval_s": 0.1}),
    ("gyro-rate-not-whole", {"gyro.rate_hz": 3.0}),
    ("gyro-rate-above-step", {"gyro.rate_hz": 20.0}),
    ("gyro-rate-slow", {"gyro.rate_hz": 0.001}),
    ("gyro-rate-denormal", {"gyro.rate_hz": 5e-324}),
    ("st-rate-not-whole", {"star_tracker.rate_hz": 7.0}),
    ("st-rate-slow", {"star_tracker.rate_hz": 1e-6}),
    ("st-rate-huge", {"star_tracker.rate_hz": 1e308}),
]


def m_timing(rng, p, v=None):
    label, sets = pick(rng, TIMING, v)
    doc = p.doc_copy()
    for k, v in sets.items():
        put(doc, parse_path(k), v)
    return f"timing-{label}", "", doc


TABLE_EDITS = [
    ("noise-not-increasing", "star_tracker.noise_rates_deg_s", [0.1, 0.1, 1.0, 4.0]),
    ("noise-decreasing", "star_tracker.noise_rates_deg_s", [4.0, 1.0, 0.5, 0.1]),
    ("noise-negative-rate", "star_tracker.noise_rates_deg_s", [-0.1, 0.5, 1.0, 4.0]),
    ("noise-half-turn", "star_tracker.noise_x_arcsec_3sigma", [0.0, 0.0, 0.0, 648000.0]),
    ("noise-over-half-turn", "star_tracker.noise_y_arcsec_3sigma", [7.5, 10.8, 17.3, 648000.1]),
    ("noise-zero", "star_tracker.noise_z_arcsec_3sigma", [0.0, 0.0, 0.0, 0.0]),
    ("noise-len3", "star_tracker.noise_x_arcsec_3sigma", [7.5, 10.8, 17.3]),
    ("max-rate-zero", "star_tracker.max_rate_deg_s", 0.0),
    ("max-rate-denormal", "star_tracker.max_rate_deg_s", 5e-324),
    ("max-rate-gate", "star_tracker.max_rate_deg_s", 1.5),
    ("run-empty", "estimators.run", []),
    ("run-duplicate", "estimators.run", ["kf", "kf"]),
    ("run-unknown", "estimators.run", ["kf", "ukf"]),
    ("run-uppercase", "estimators.run", ["KF"]),
    ("run-string", "estimators.run", "kf"),
    ("run-smo-only", "estimators.run", ["smo"]),
    ("run-five", "estimators.run", ["kf", "ekf", "mekf", "smo", "kf"]),
    ("feedback-unknown", "control.feedback", "kalman"),
    ("feedback-mekf", "control.feedback", "mekf"),
    ("feedback-kf", "control.feedback", "kf"),
    ("feedback-uppercase", "control.feedback", "TRUTH"),
    ("kp-zero", "control.kp_n_m", [0.0, 0.0, 0.0]),
    ("kp-negative", "control.kp_n_m", [1.0, -1.0, 1.0]),
    ("kp-len2", "control.kp_n_m", [1.0, 1.0]),
    ("kp-huge", "control.kp_n_m", [1e308, 1e308, 1e308]),
    ("kd-nan", "control.kd_n_m_s", [NAN, 1.0, 1.0]),
    ("kd-huge", "control.kd_n_m_s", [1e308, 1e308, 1e308]),
    ("saturation-zero", "control.saturation_n_m", [0.0, 1.0, 1.0]),
    ("saturation-denormal", "control.saturation_n_m", [5e-324, 5e-324, 5e-324]),
    ("saturation-inf", "control.saturation_n_m", [INF, INF, INF]),
    ("wn-huge", "control.natural_frequency_rad_s", 1e200),
    ("substeps-zero", "estimators.smo.substeps", 0),
    ("substeps-1000", "estimators.smo.substeps", 1000),
    ("substeps-1001", "estimators.smo.substeps", 1001),
    ("substeps-u32max", "estimators.smo.substeps", 2**32 - 1),
    ("boundary-denormal", "estimators.smo.boundary_layer", 5e-324),
    ("boundary-zero", "estimators.smo.boundary_layer", 0.0),
    ("gains-huge", "estimators.smo.switching_gain", [1e308] * 7),
    ("luenberger-huge", "estimators.smo.luenberger_gain", [1e308] * 7),
    ("covariance-denormal", "estimators.initial_covariance", 5e-324),
    ("covariance-huge", "estimators.initial_covariance", 1e308),
    ("unmodelled-huge", "estimators.unmodelled_torque_n_m", 1e308),
    ("qnoise-huge", "estimators.quaternion_process_noise_per_s", 1e308),
    ("mekf-rw-huge", "estimators.mekf.misalignment_random_walk_arcsec_per_sqrt_h", 1e308),
    ("rate-huge", "initial.rate_body_lvlh_rad_s", [1e30, 1e30, 1e30]),
    ("altitude-denormal", "orbit.altitude_km", 5e-324),
    ("altitude-huge", "orbit.altitude_km", 1e308),
    ("mu-denormal", "orbit.earth_mu_m3_s2", 5e-324),
    ("mu-huge", "orbit.earth_mu_m3_s2", 1e308),
    ("radius-huge", "orbit.earth_radius_km", 1e308),
    ("dipole-huge", "torques.magnetic.earth_dipole_t_m3", 1e308),
    ("latitude-huge", "torques.magnetic.latitude_factor", -1e308),
    ("arw-huge", "gyro.arw_rad_per_sqrt_s", 1e308),
    ("bias-huge", "gyro.initial_bias_deg_h", [1e308, 0.0, 0.0]),
    ("name-blank", "name", "   "),
    ("name-empty", "name", ""),
    ("description-absent", "description", None),
    ("description-nonstring", "description", 1),
]


def m_field_edit(rng, p, v=None):
    label, path, value = pick(rng, TABLE_EDITS, v)
    doc = p.doc_copy()
    path = parse_path(path)
    if value is None:
        remove(doc, path)
    else:
        put(doc, path, copy.deepcopy(value))
    return f"field-{label}", path, doc


# (mutation, weight in the random fill). Every mutation appears at least once, in this order.
MUTATIONS = [
    (m_edge_number, 14),
    (m_huge_int, 3),
    (m_odd_literal, 4),
    (m_float_for_int, 1),
    (m_int_for_float, 2),
    (m_str_for_num, 2),
    (m_bool_for_num, 1),
    (m_str_for_bool, 1),
    (m_num_for_bool, 1),
    (m_num_for_str, 1),
    (m_bad_string, 1),
    (m_array_short, 2),
    (m_array_long, 2),
    (m_array_empty, 1),
    (m_array_nested, 1),
    (m_array_mixed, 1),
    (m_array_to_scalar, 1),
    (m_scalar_to_array, 1),
    (m_table_to_scalar, 1),
    (m_table_empty, 1),
    (m_scalar_to_table, 1),
    (m_key_delete, 3),
    (m_key_unknown, 2),
    (m_key_case, 1),
    (m_key_typo, 1),
    (m_key_dup, 2),
    (m_inline_key_dup, 1),
    (m_table_dup, 1),
    (m_dotted_conflict, 1),
    (m_heads_count, 1),
    (m_truncate, 4),
    (m_truncate_utf8, 1),
    (m_byte_flip, 4),
    (m_byte_random, 2),
    (m_invalid_utf8, 2),
    (m_nul_byte, 1),
    (m_bare_file, 2),
    (m_long_string, 1),
    (m_long_key, 1),
    (m_long_array, 1),
    (m_deep_array, 1),
    (m_deep_inline_table, 1),
    (m_deep_header, 1),
    (m_multi, 3),
    (m_scaled, 4),
    (m_disp, 8),
    (m_disp_range, 4),
    (m_disp_misplaced, 1),
    (m_attitude, 3),
    (m_quaternion, 3),
    (m_direction, 1),
    (m_inertia, 2),
    (m_timing, 3),
    (m_field_edit, 8),
]


# Mutations with a table of variants: each variant is generated once before the random fill.
VARIANTS = [
    (m_edge_number, EDGE_NUMBERS),
    (m_huge_int, HUGE_INTS),
    (m_odd_literal, ODD_LITERALS),
    (m_bare_file, BARE_KINDS),
    (m_disp, DISP_VARIANTS),
    (m_disp_range, DISP_RANGE),
    (m_attitude, ATTITUDE_VARIANTS),
    (m_quaternion, QUAT_VALUES),
    (m_direction, DIRECTIONS),
    (m_inertia, INERTIAS),
    (m_timing, TIMING),
    (m_field_edit, TABLE_EDITS),
    (m_deep_array, ARRAY_DEPTHS),
    (m_deep_inline_table, TABLE_DEPTHS),
]


def sanitise(s, limit=80):
    s = re.sub(r"\[(\d+)\]", r".\1", s)
    s = re.sub(r"[^A-Za-z0-9._-]", "_", s)
    return s[:limit].strip("._-")


def load_presets():
    return [Preset(f.stem, f.read_text()) for f in sorted(PRESET_DIR.glob("*.toml"))]


def generate(count, seed, out):
    rng = random.Random(seed)
    presets = load_presets()
    with_variants = {m for m, _ in VARIANTS}
    schedule = [(m, i) for m, table in VARIANTS for i in range(len(table))]
    schedule += [(m, None) for m, _ in MUTATIONS if m not in with_variants]
    weights = [w for _, w in MUTATIONS]
    while len(schedule) < count:
        schedule.append((rng.choices([m for m, _ in MUTATIONS], weights)[0], None))
    schedule = schedule[:count]
    width = max(3, len(str(count)))
    out.mkdir(parents=True, exist_ok=True)
    for f in out.glob("*.toml"):
        f.unlink()
    seen = set()
    total = 0
    for n, (mutation, variant) in enumerate(schedule, 1):
        for _attempt in range(50):
            preset = rng.choice(presets)
            label, target, payload = mutation(rng, preset, variant) if variant is not None else mutation(rng, preset)
            if isinstance(payload, dict):
                payload = dumps(payload)
            if isinstance(payload, str):
                payload = payload.encode()
            digest = hashlib.sha256(payload).digest()
            if digest not in seen:
                break
        seen.add(digest)
        target = path_str(target) if isinstance(target, tuple) else str(target)
        name = f"{n:0{width}d}-{label}" + (f"--{sanitise(target)}" if target else "") + ".toml"
        if not getattr(mutation, "bare", False):
            header = f"# fuzz {n:0{width}d}: {label}" + (f" at {target}" if target else "")
            header += f", from {preset.name} (scripts/fuzz-corpus.py --seed {seed})\n"
            payload = header.encode() + payload
        (out / name).write_bytes(payload)
        total += len(payload)
    print(f"wrote {count} files, {total} bytes, to {out}", file=sys.stderr)


# ---------------------------------------------------------------------------------------------
# Measuring the corpus with a binary.

CRASH_MARKERS = ("panicked", "RUST_BACKTRACE", "stack overflow", "Segmentation", "Aborted")


def check(attmc, f, timeout=60):
    try:
        r = subprocess.run([attmc, "scenario", "check", str(f)], capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, "", f"timed out after {timeout} s"
    return r.returncode, r.stdout.decode(errors="replace"), r.stderr.decode(errors="replace")


def message_ok(stderr):
    """A rejection names a field (`path`) or says the TOML (or its UTF-8 text) is malformed."""
    return bool(re.search(r"`[A-Za-z_][^`\n]*`", stderr)) or "TOML" in stderr or "valid UTF-8" in stderr


def nonfinite_stats(stats):
    bad = []
    with open(stats, newline="") as fh:
        for row in csv.DictReader(fh):
            if int(row.get("count") or 0) == 0:
                continue
            for col in ("mean", "std", "rms", "min", "max", "p50", "p95", "p99"):
                v = row.get(col, "")
                try:
                    if not math.isfinite(float(v)):
                        bad.append(f"t={row['t_s']} {row['estimator']} {row['metric']} {col}={v}")
                except ValueError:
                    bad.append(f"t={row['t_s']} {row['estimator']} {row['metric']} {col}={v!r}")
    return bad


def run_one(attmc, f, timeout=120):
    tmp = tempfile.mkdtemp(prefix="attmc-fuzz-")
    out = os.path.join(tmp, "out")
    cmd = [attmc, "run", "--backend", "cpu", "--runs", "1", "--duration", "2", "--scenario", str(f), "--out", out, "--quiet"]
    try:
        r = subprocess.run(cmd, capture_output=True, timeout=timeout)
        rc, err = r.returncode, r.stderr.decode(errors="replace")
        stats = os.path.join(out, "stats.csv")
        bad = nonfinite_stats(stats) if rc == 0 and os.path.exists(stats) else []
        draws, excluded = [], False
        if rc == 0 and os.path.exists(os.path.join(out, "runs.csv")):
            draws, excluded = run_summary(os.path.join(out, "runs.csv"))
    except subprocess.TimeoutExpired:
        rc, err, bad, draws, excluded = None, f"timed out after {timeout} s", [], [], False
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return rc, err, bad, draws, excluded


def run_summary(runs):
    """Non-finite dispersed draws (columns named by a dotted path) and whether the controller's
    run was flagged diverged (the true state itself went non-finite or far off)."""
    draws, control = [], False
    with open(runs, newline="") as fh:
        for row in csv.DictReader(fh):
            for k, v in row.items():
                if "." in k:
                    try:
                        if not math.isfinite(float(v)):
                            draws.append(f"{k}={v}")
                    except ValueError:
                        draws.append(f"{k}={v!r}")
            control = control or row.get("control_diverged") not in (None, "0", "false")
    return draws, control


def read_expected(path):
    exp = {}
    for line in Path(path).read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, code = line.split()
            exp[name] = int(code)
    return exp


def measure(attmc, out, expected, do_run, verify):
    files = sorted(out.glob("*.toml"))
    codes = {}
    anomalies = []
    for f in files:
        rc, _stdout, err = check(attmc, f)
        codes[f.name] = rc
        crashed = any(m in err for m in CRASH_MARKERS)
        if rc not in (0, 2) or crashed:
            anomalies.append(f"CHECK {f.name}: exit {rc}\n    {attmc} scenario check {f}\n    {err.strip()[:2000]}")
        elif rc == 2 and not message_ok(err):
            anomalies.append(f"CHECK-MESSAGE {f.name}: exit 2 without a field or TOML error\n    {attmc} scenario check {f}\n    {err.strip()[:2000]}")
    if verify:
        exp = read_expected(expected)
        diff = [f"{n}: expected {exp.get(n)}, got {codes.get(n)}" for n in sorted(set(exp) | set(codes)) if exp.get(n) != codes.get(n)]
        for d in diff:
            print(d)
        for a in anomalies:
            print(a)
        return 1 if diff or anomalies else 0
    accepted = [f for f in files if codes[f.name] == 0]
    run_codes = {}
    notes = []
    if do_run:
        for f in accepted:
            rc, err, bad, draws, control_diverged = run_one(attmc, f)
            run_codes[f.name] = rc
            cmd = f"{attmc} run --backend cpu --runs 1 --duration 2 --scenario {f} --out $(mktemp -d)/out --quiet"
            if rc not in (0, 2) or any(m in err for m in CRASH_MARKERS):
                anomalies.append(f"RUN {f.name}: exit {rc}\n    {cmd}\n    {err.strip()[:2000]}")
            elif rc == 2 and not err.strip():
                anomalies.append(f"RUN-MESSAGE {f.name}: exit 2 without a message\n    {cmd}")
            elif bad:
                anomalies.append(f"RUN-NONFINITE {f.name}: {len(bad)} non-finite statistics in stats.csv, first: {'; '.join(bad[:4])}\n    {cmd}")
            elif draws:
                anomalies.append(f"RUN-NONFINITE-DRAW {f.name}: runs.csv records non-finite draws {', '.join(draws[:4])}\n    {cmd}")
            if rc == 0 and control_diverged:
                notes.append(f"{f.name}: accepted, but the run's true state diverged (control_diverged; every statistic of the run excluded)")
    version = subprocess.run([attmc, "--version"], capture_output=True, text=True).stdout.strip()
    with open(expected, "w") as fh:
        fh.write("# Expected exit code of `attmc scenario check FILE` for each file of tests/fuzz/scenarios/:\n")
        fh.write("# 0 accepted, 2 rejected with a message. Measured with " + version + " by\n")
        fh.write("# `scripts/fuzz-corpus.py --measure ATTMC`; regenerate it whenever the corpus or the loader's rules change.\n")
        for name in sorted(codes):
            fh.write(f"{name} {codes[name]}\n")
    n_acc = sum(1 for c in codes.values() if c == 0)
    n_rej = sum(1 for c in codes.values() if c == 2)
    print(f"{len(files)} files: {n_acc} accepted, {n_rej} rejected, {len(files) - n_acc - n_rej} other")
    if do_run:
        hist = {}
        for c in run_codes.values():
            hist[c] = hist.get(c, 0) + 1
        print(f"runs of the accepted files: exit codes {dict(sorted(hist.items(), key=lambda kv: str(kv[0])))}")
    for a in anomalies:
        print(a)
    for n in notes:
        print("NOTE " + n)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=DEFAULT_COUNT)
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--measure", metavar="ATTMC", help="measure the corpus with this binary and write --expected")
    ap.add_argument("--verify", metavar="ATTMC", help="check the corpus against --expected with this binary")
    ap.add_argument("--expected", type=Path, default=DEFAULT_EXPECTED)
    ap.add_argument("--run", action="store_true", help="with --measure, also run every accepted file")
    a = ap.parse_args()
    if a.measure or a.verify:
        sys.exit(measure(a.measure or a.verify, a.out, a.expected, a.run, bool(a.verify)))
    generate(a.count, a.seed, a.out)


if __name__ == "__main__":
    main()
