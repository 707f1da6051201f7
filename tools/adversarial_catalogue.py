#!/usr/bin/env python3
"""A catalogue of mutated inputs for every kind of input readerlab reads (issue 41).

From one seed it generates the same cases every time: the bundled scenarios, presets and
experiments with keys removed, values at extremes, tables duplicated, bytes flipped and files cut;
`--set` overrides; command lines; rollout action files; run folders (a tiny run trained once,
then per case one thing in it changed: a flipped byte, a deleted file, a cut metrics.csv, an
edited header, another run's checkpoint); and demonstration sets in the v3.0 and v2.1 layouts.
Each case runs in a folder of its own and is classified by the exit-code contract of the README's
"Failure behaviour":

    OK-REFUSED   exit 2 with exactly one line on stderr (exit 1 where the case makes an output
                 that cannot be written)
    OK-ACCEPTED  exit 0: listed in the report as a silent case for a human to judge
    BUG          exit 70 (readerlab's panic line) or 101 (a raw Rust panic)
    ABORT        exit 134 or 137, or killed by a signal
    TIMEOUT      ran past --timeout
    OTHER        anything else (a multi-line error, exit 1 without cause, ...)

and checked for data loss: a refused command leaves every file of the run folder or set it was
given byte for byte as it was (leftover temporaries are listed), a reading command (`eval`,
`demos info`, ...) changes nothing, and an accepted resume keeps the metrics rows before the
checkpoint. The markdown report lists every BUG, ABORT, TIMEOUT, data loss and malformed error
in full with the command that reproduces it, and every exit 0 with its mutation.

    python3 tools/adversarial_catalogue.py --bin target/debug/readerlab --out report.md
    python3 tools/adversarial_catalogue.py --case run-0012 --keep   # one case again, folder kept

Exit status: 0 when no case is a BUG, ABORT or data loss, 1 otherwise, 3 when the fixtures
(a tiny run, a tiny demonstration set) cannot be made. Needs only the standard library; the
cases that edit values inside parquet files need pyarrow and are left out without it.
"""

from __future__ import annotations

import argparse
import collections
import fcntl
import hashlib
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Small settings for the fixture run: a checkpoint every 2 episodes, two learning steps each.
TINY_RUN = [
    "--set", "train.episodes=4", "--set", "train.checkpoint_every=2", "--set", "train.eval_every=2",
    "--set", "train.eval_episodes=1", "--set", "learner.learning_steps=2", "--set", "learner.start_episodes=1",
    "--set", "learner.batch_size=2", "--set", "learner.hidden_size=8", "--set", "learner.lstm_size=8",
    "--set", "learner.advantage_samples=2", "--set", "task.time_limit=50",
]
ACTION_SIZE = {"mountain-car-continuous": 1, "po-mountain-car-continuous": 1, "sequential-reach": 2, "sequential-touch": 6}
# Keys whose large but valid values make a command legitimately long: a timeout there is no hang.
BUDGET_KEYS = {"episodes", "time_limit", "count", "eval_episodes", "learning_steps", "pretrain_epochs", "value_warmup_steps",
               "experience_capacity", "checkpoint_every", "eval_every", "start_episodes", "batch_size", "hidden_size",
               "lstm_size", "advantage_samples", "seeds", "substeps", "policy_hold_window"}
CLASSES = ["OK-REFUSED", "OK-ACCEPTED", "BUG", "ABORT", "TIMEOUT", "OTHER"]
KINDS = ["scenario", "preset", "experiment", "set", "cli", "actions", "run", "demos", "demos-v2.1"]
DELETE = object()


@dataclass
class Case:
    kind: str
    mutation: str
    argv: list[str]
    ops: list[tuple] = field(default_factory=list)
    # Folders (relative to the case folder) a refused command must leave byte for byte.
    watch: list[str] = field(default_factory=list)
    # A reading command: it must change nothing in `watch` whatever its exit.
    reader: bool = False
    # A run folder whose metrics rows up to the checkpoint an accepted resume must keep, and the
    # fixture whose rows those are.
    resume: str | None = None
    base: str | None = None
    # What exit 0 means: "accept" (the mutation is valid), "refuse" (it changes meaning, so exit 0
    # is suspicious) or "judge" (either may be right), with why.
    expect: str = "judge"
    why: str = ""
    stdin: bytes | None = None
    # A timeout is expected (a large but valid budget), not a hang.
    slow_ok: bool = False
    # The case makes an output that cannot be written: exit 1 with one line is the contract.
    unwritable: bool = False
    id: str = ""


@dataclass
class Result:
    case: Case
    cls: str
    rc: int | None
    seconds: float
    stderr_lines: int
    first_line: str
    error_line: str
    data_lost: list[str]
    leftovers: list[str]
    contract: list[str]
    silent: str = ""


# ---------------------------------------------------------------------------------------------
# TOML text mutations

HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]\[]*?)\s*(\]\]?)\s*(#.*)?$")
KEYLINE = re.compile(r'^(\s*)((?:"[^"]*"|[A-Za-z0-9_\-]+)(?:\s*\.\s*(?:"[^"]*"|[A-Za-z0-9_\-]+))*)(\s*=\s*)(.*)$')


@dataclass
class Entry:
    line: int
    section: str
    key: str
    text: str
    value: object


def toml_entries(text: str) -> tuple[list[Entry], list[tuple[int, str, bool]]]:
    """The one-line `key = value` entries of a TOML text and its table headers (line, name, array)."""
    entries, headers, section = [], [], ""
    for i, line in enumerate(text.split("\n")):
        m = HEADER.match(line)
        if m:
            section = m.group(2)
            headers.append((i, section, m.group(1) == "[["))
            continue
        m = KEYLINE.match(line)
        if not m:
            continue
        try:
            value = tomllib.loads("k = " + m.group(4))["k"]
        except tomllib.TOMLDecodeError:
            continue
        entries.append(Entry(i, section, m.group(2), m.group(4), value))
    return entries, headers


def long_array(n: int) -> str:
    return "[" + ", ".join(["1e308"] * n) + "]"


# (TOML text, label, what exit 0 would mean): NaN, infinities, wrong types and values TOML cannot
# hold must be refused; finite extremes may be in a key's range.
EXTREMES = [
    ("0", "0", "judge"), ("-1", "-1", "judge"), ("1e308", "1e308", "judge"), ("-1e308", "-1e308", "judge"),
    ("nan", "nan", "refuse"), ("inf", "inf", "refuse"), ("-inf", "-inf", "refuse"),
    ("9223372036854775807", "i64::MAX", "judge"), ("-9223372036854775808", "i64::MIN", "judge"),
    ("18446744073709551615", "u64::MAX (not a TOML integer)", "refuse"), ("5e-324", "5e-324", "judge"),
    ("-0.0", "-0.0", "judge"), ('""', "empty string", "refuse"), ('"' + "x" * 5000 + '"', "5000-character string", "refuse"),
    ('"\\u001b[2J\\r\\t\\u202eevil\\u0000"', "string with control characters", "refuse"), ("true", "true", "refuse"),
    ("[]", "empty array", "refuse"), ("[1, 2, 3]", "array [1, 2, 3]", "refuse"), ("{ a = 1 }", "inline table", "refuse"),
    ('"1.0"', 'string "1.0"', "refuse"), ("1979-05-27T07:32:00Z", "datetime", "refuse"), (long_array(1000), "array of 1000 x 1e308", "refuse"),
    ("0.5", "0.5", "judge"), ("100000000", "1e8 as integer", "judge"), ("1e-30", "1e-30", "judge"), ("2", "2", "judge"),
]
FREE_TEXT_KEYS = {"description", "claim", "label"}


def value_expect(entry: Entry, new_text: str, label: str, expect: str) -> tuple[str, str]:
    """What exit 0 on `entry` replaced by `new_text` means."""
    key = entry.key.split(".")[-1].strip('"')
    try:
        new = tomllib.loads("k = " + new_text)["k"]
    except tomllib.TOMLDecodeError:
        return "refuse", "not valid TOML"
    if key in FREE_TEXT_KEYS and isinstance(new, str):
        return ("accept" if label != "string with control characters" else "judge"), f"`{key}` is free text"
    old = entry.value
    numbers = (int, float)
    same_kind = type(old) is type(new) or (isinstance(old, float) and type(new) is int)
    if not same_kind and not (type(old) in numbers and type(new) in numbers):
        return "refuse", f"a {type(new).__name__} where the file has a {type(old).__name__}"
    if type(old) is int and type(new) is float:
        return "refuse", "a float where the file has an integer"
    return expect, label


def scenario_mutation(rng: random.Random, text: str, removal: str = "judge") -> tuple[str, str, str, str, Entry | None, str | None]:
    """One random mutation of a TOML text: (new text, description, expect, why, entry, new value label)."""
    entries, headers = toml_entries(text)
    lines = text.split("\n")
    r = rng.random()
    if r < 0.55 and entries:
        e = rng.choice(entries)
        new_text, label, expect = rng.choice(EXTREMES)
        expect, why = value_expect(e, new_text, label, expect)
        lines[e.line] = f"{e.key} = {new_text}"
        return "\n".join(lines), f"[{e.section}] {e.key} = {label} (was {short(e.text, 40)})", expect, why, e, label
    if r < 0.67 and entries:
        e = rng.choice(entries)
        del lines[e.line]
        return "\n".join(lines), f"[{e.section}] {e.key} removed", removal, "its default applies", e, None
    if r < 0.72 and entries:
        e = rng.choice(entries)
        lines.insert(e.line + 1, lines[e.line])
        return "\n".join(lines), f"[{e.section}] {e.key} given twice", "refuse", "a duplicate key is not TOML", e, None
    if r < 0.78 and entries:
        e = rng.choice(entries)
        bare = e.key.strip('"')
        typo = bare[:-1] if len(bare) > 2 else bare + "x"
        lines[e.line] = f'"{typo}" = {e.text}' if e.key.startswith('"') else f"{typo} = {e.text}"
        return "\n".join(lines), f"[{e.section}] {e.key} misspelt as {typo}", "refuse", "an unknown key would be ignored", e, None
    if r < 0.83 and headers:
        i, name, array = rng.choice(headers)
        nxt = [h[0] for h in headers if h[0] > i]
        block = lines[i:nxt[0] if nxt else len(lines)]
        return text + "\n" + "\n".join(block) + "\n", f"table [{name}] duplicated at the end", "judge" if array else "refuse", \
            "an array of tables may repeat" if array else "a duplicate table is not TOML", None, None
    data = text.encode()
    if r < 0.93:
        off = rng.randrange(len(data))
        x = rng.randrange(1, 256)
        flipped = bytearray(data)
        flipped[off] ^= x
        line_start = data.rfind(b"\n", 0, off) + 1
        in_comment = b"#" in data[line_start:off] and data[line_start:off].count(b'"') % 2 == 0
        printable = 0x20 <= flipped[off] < 0x7F
        expect, why = ("accept", "inside a comment") if in_comment and printable else ("judge", "")
        return flipped.decode("utf-8", "surrogateescape"), f"byte {off} of {len(data)} xor 0x{x:02x} ({data[off:off + 1]!r} -> {bytes(flipped[off:off + 1])!r})", expect, why, None, None
    off = rng.randrange(len(data))
    return data[:off].decode("utf-8", "surrogateescape"), f"cut to {off} of {len(data)} bytes", "judge", "the keys after the cut may default", None, None


def short(text: str, n: int = 120) -> str:
    text = text.encode("unicode_escape", "backslashreplace").decode("ascii") if any(ord(c) < 32 or ord(c) > 126 for c in text) else text
    return text if len(text) <= n else text[: n - 1] + "…"


def encoded(text: str) -> bytes:
    return text.encode("utf-8", "surrogateescape")


# ---------------------------------------------------------------------------------------------
# Fixtures: made once per catalogue run, copied into each case's folder.


def run_ok(argv: list[str], cwd: Path) -> None:
    p = subprocess.run(argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"fixture command failed ({p.returncode}): {' '.join(argv)}\n{p.stderr}")


def build_fixtures(binary: Path, work: Path) -> dict[str, Path]:
    fx = work / "fixtures"
    if fx.exists():
        shutil.rmtree(fx)
    fx.mkdir(parents=True)
    b = str(binary)
    car = str(ROOT / "scenarios" / "po_mountain_car.toml")
    run_ok([b, "train", car, *TINY_RUN, "--out", "run4", "--quiet"], fx)
    shutil.copytree(fx / "run4", fx / "run6")
    run_ok([b, "train", "--resume", "run6", "--episodes", "6", "--quiet"], fx)
    # A run killed after episode 6's row and before its checkpoint: run6's rows, run4's checkpoint.
    (fx / "killed").mkdir()
    for name in ("scenario.toml", "metrics.csv"):
        shutil.copy2(fx / "run6" / name, fx / "killed" / name)
    shutil.copytree(fx / "run4" / "checkpoint", fx / "killed" / "checkpoint")
    run_ok([b, "train", car, *TINY_RUN, "--seed", "1", "--out", "other", "--quiet"], fx)
    # The same command again: the same files but for the run id.
    run_ok([b, "train", car, *TINY_RUN, "--out", "twin", "--quiet"], fx)
    run_ok([b, "demos", "record", "--scenario", car, "--source", "scripted", "--episodes", "2", "--out", "set"], fx)
    reach = str(ROOT / "scenarios" / "sequential_reach.toml")
    run_ok([b, "demos", "record", "--scenario", reach, "--source", "scripted", "--episodes", "1", "--out", "set_reach"], fx)
    for p in fx.rglob(".lock"):
        p.unlink()
    return {
        "run4": fx / "run4", "run6": fx / "run6", "killed": fx / "killed", "other": fx / "other", "twin": fx / "twin",
        "set": fx / "set", "set_reach": fx / "set_reach", "v21": ROOT / "tests" / "fixtures" / "lerobot-v2.1" / "po_mountain_car",
        "v21_reach": ROOT / "tests" / "fixtures" / "lerobot-v2.1" / "sequential_reach",
    }


def checkpoint_episode(run: Path) -> int:
    return json.loads((run / "checkpoint" / "state.json").read_text())["episode"]


# ---------------------------------------------------------------------------------------------
# The catalogue


def bundled(pattern: str) -> list[Path]:
    return sorted(ROOT.glob(pattern))


def actions_for(kind: str, n: int = 5) -> bytes:
    return ("".join("[" + ", ".join(["0.0"] * ACTION_SIZE.get(kind, 1)) + "]\n" for _ in range(n))).encode()


def gen_scenarios(rng: random.Random, n: int) -> list[Case]:
    files = bundled("scenarios/*.toml")
    cases = []
    for i in range(n):
        f = files[i] if i < len(files) else rng.choice(files)
        text = f.read_text()
        kind = tomllib.loads(text)["task"]["kind"]
        new, desc, expect, why, entry, label = scenario_mutation(rng, text, removal="accept")
        rel = f.relative_to(ROOT).as_posix()
        key = entry.key.split(".")[-1] if entry else ""
        budget = key in BUDGET_KEYS and label is not None and expect != "refuse"
        cmd = rng.choice(["rollout", "rollout", "train", "train-learn", "record"]) if not budget else "rollout"
        ops = [("tree", ROOT / "scenarios", "scenarios"), ("write", rel, encoded(new)), ("write", "actions.jsonl", actions_for(kind))]
        if cmd == "rollout":
            argv = ["rollout", "--scenario", rel, "--actions", "actions.jsonl"]
        elif cmd == "record":
            argv = ["demos", "record", "--scenario", rel, "--source", "scripted", "--episodes", "1", "--out", "set"]
        else:
            argv = ["train", rel, "--set", "train.episodes=2", "--out", "run", "--quiet"]
            if cmd == "train-learn":
                for k, v in (("learner.start_episodes", "1"), ("learner.learning_steps", "1"), ("learner.batch_size", "2")):
                    if not entry or entry.key != k.split(".")[1]:
                        argv[-3:-3] = ["--set", f"{k}={v}"]
        cases.append(Case("scenario", f"{rel}: {desc}", argv, ops, expect=expect, why=why, slow_ok=budget))
    return cases


def gen_presets(rng: random.Random, n: int) -> list[Case]:
    files = bundled("scenarios/presets/*.toml")
    cases = []
    for i in range(n):
        f = files[i % len(files)] if i < 2 * len(files) else rng.choice(files)
        new, desc, expect, why, entry, label = scenario_mutation(rng, f.read_text(), removal="accept")
        rel = f.relative_to(ROOT).as_posix()
        argv = ["train", "scenarios/po_mountain_car.toml", "--preset", rel, "--set", "train.episodes=2", "--set", "learner.hidden_size=8",
                "--set", "learner.lstm_size=8", "--out", "run", "--quiet"]
        key = entry.key if entry else ""
        for k, v in (("pretrain_epochs", "1"), ("value_warmup_steps", "0")):
            if key != k:
                argv[4:4] = ["--set", f"learner.{k}={v}"]
        slow = key in BUDGET_KEYS and label is not None and expect != "refuse"
        cases.append(Case("preset", f"{rel}: {desc}", argv, [("tree", ROOT / "scenarios", "scenarios"), ("write", rel, encoded(new))],
                          expect=expect, why=why, slow_ok=slow))
    return cases


def gen_experiments(rng: random.Random, n: int) -> list[Case]:
    files = bundled("scenarios/experiments/**/*.toml")
    tiny = ROOT / "tests" / "fixtures" / "experiments" / "tiny.toml"
    cases, covered = [], 0
    for i in range(n):
        # Every eighth case carries out the tiny experiment (eight runs of four episodes).
        run_it = i % 8 == 7
        if run_it or rng.random() < 0.1:
            f = tiny
        else:
            # Every bundled experiment first, then any.
            f = files[covered] if covered < len(files) else rng.choice(files)
            covered += 1
        new, desc, expect, why, entry, label = scenario_mutation(rng, f.read_text())
        rel = f.relative_to(ROOT).as_posix()
        ops = [("tree", ROOT / "scenarios", "scenarios"), ("write", rel, encoded(new))]
        key = entry.key.strip('"').split(".")[-1] if entry else ""
        slow = key in BUDGET_KEYS and label is not None and expect != "refuse"
        if run_it and not slow:
            argv = ["experiment", rel, "--jobs", "1", "--runs", "runs"]
        else:
            argv = ["experiment", rel, *rng.choice([["--list"], ["--list"], ["--quick", "--list"], ["--slurm"]]), "--runs", "runs"]
        cases.append(Case("experiment", f"{rel}: {desc}", argv, ops, expect=expect, why=why, slow_ok=slow and run_it))
    return cases


ODD_VALUES = [
    ("nan", "refuse"), ("inf", "refuse"), ("-inf", "refuse"), ("1e308", "judge"), ("-1e308", "judge"), ("", "refuse"), ("0", "judge"),
    ("-1", "judge"), ("18446744073709551615", "refuse"), ("9223372036854775808", "refuse"), ("1e999", "refuse"), ("[1,2", "refuse"),
    ('"unterminated', "refuse"), ("true", "refuse"), ("{}", "refuse"), ("[]", "refuse"), ("a\x1b[31mb", "refuse"),
    ("x" * 100000, "refuse"), ("0x10", "judge"), ("1_000", "judge"), ("  5  ", "judge"), ("5 # comment", "judge"), ('"5"', "refuse"),
    ("1979-05-27", "refuse"), ("nan.0", "refuse"), ("1\n2", "refuse"), ("1e-320", "judge"), ("2", "judge"), ("0.5", "judge"),
    ("\udcff\udcfe", "refuse"),
]
ODD_KEYS = [
    ("", "refuse"), ("task", "refuse"), ("task.", "refuse"), (".time_limit", "refuse"), ("task.time_limit.x", "refuse"),
    ("nosuch.key", "refuse"), ("task.nosuch", "refuse"), ("TASK.TIME_LIMIT", "refuse"), ("task..time_limit", "refuse"),
    ("task.time_limit ", "judge"), ("scenario.name", "judge"), ("demos.path", "judge"), ("task.kind", "judge"),
]


def gen_sets(rng: random.Random, n: int) -> list[Case]:
    files = [ROOT / "scenarios" / "po_mountain_car.toml"] * 3 + bundled("scenarios/*.toml")
    cases = []
    for i in range(n):
        f = rng.choice(files)
        text = f.read_text()
        task = tomllib.loads(text)["task"]["kind"]
        entries, _ = toml_entries(text)
        if rng.random() < 0.25:
            key, expect = rng.choice(ODD_KEYS)
            value = rng.choice(["1", "../../x", "a/b", "x\x1b]0;t\x07", "nosuch-task", "/"]) if key in ("scenario.name", "demos.path", "task.kind") else "1"
            why = "an odd key"
        else:
            e = rng.choice(entries)
            key = f"{e.section}.{e.key}"
            value, expect = rng.choice(ODD_VALUES)
            why = "an odd value"
            if e.key in FREE_TEXT_KEYS and expect == "refuse" and "\x1b" not in value and "\n" not in value:
                expect, why = "judge", "an odd value of a free-text key"
        short_key = key.split(".")[-1]
        budget = short_key in BUDGET_KEYS and expect != "refuse"
        rel = f.relative_to(ROOT).as_posix()
        override = f"{key}={value}"
        if rng.random() < 0.1:
            override, why, expect = key, "no `=`", "refuse"
        if rng.random() < 0.5 or budget:
            argv = ["rollout", "--scenario", rel, "--actions", "actions.jsonl", "--set", override]
        else:
            argv = ["train", rel, "--set", "train.episodes=2", "--set", override, "--out", "run", "--quiet"]
        ops = [("tree", ROOT / "scenarios", "scenarios"), ("write", "actions.jsonl", actions_for(task))]
        cases.append(Case("set", f"{rel}: --set {short(override, 80)} ({why})", argv, ops, expect=expect, slow_ok=budget))
    return cases


def gen_cli(fx: dict[str, Path]) -> list[Case]:
    car = "scenarios/po_mountain_car.toml"
    base_ops = [("tree", ROOT / "scenarios", "scenarios"), ("write", "actions.jsonl", actions_for("po-mountain-car-continuous")),
                ("tree", fx["run4"], "run"), ("tree", fx["set"], "set"), ("tree", fx["v21"], "v21")]
    R = ["rollout", "--scenario", car, "--actions", "actions.jsonl"]
    T = ["train", car, "--set", "train.episodes=2", "--out", "new", "--quiet"]
    rows = [
        ([], "no command", "refuse"), (["nosuch"], "unknown command", "refuse"), (["--version"], "--version", "accept"),
        (["help", "nosuch"], "help of an unknown command", "refuse"), (["tasks", "--bogus"], "unknown flag", "refuse"),
        ([*R, "--seed", "-1"], "negative seed", "refuse"), ([*R, "--seed", "18446744073709551615"], "seed u64::MAX", "refuse"),
        ([*R, "--seed", "9223372036854775808"], "seed i64::MAX + 1", "refuse"), ([*R, "--seed", "9223372036854775807"], "seed i64::MAX", "accept"),
        ([*R, "--seed", "1e3"], "seed 1e3", "refuse"), ([*R, "--seed", ""], "empty seed", "refuse"), ([*R, "--seed"], "--seed without a value", "refuse"),
        (["rollout", "--scenario", "nosuch.toml", "--actions", "actions.jsonl"], "missing scenario file", "refuse"),
        (["rollout", "--scenario", "scenarios", "--actions", "actions.jsonl"], "scenario is a folder", "refuse"),
        (["rollout", "--scenario", "/dev/null", "--actions", "actions.jsonl"], "scenario /dev/null", "refuse"),
        (["rollout", "--scenario", car, "--actions", "nosuch.jsonl"], "missing action file", "refuse"),
        (["rollout", "--scenario", car, "--actions", "scenarios"], "action file is a folder", "refuse"),
        ([*R, "--bogus"], "unknown flag", "refuse"), ([*R, "--set"], "--set without a value", "refuse"),
        ([*R, "--record", "/nonexistent/dir/x.rrd"], "--record into a missing folder", "unwritable"),
        ([*R, "--scenario", car], "--scenario twice", "refuse"),
        (["rollout", "--scenario", "scen\udcffario.toml", "--actions", "actions.jsonl"], "non-UTF-8 scenario path", "refuse"),
        ([*T[:-4], "--episodes", "5", "--out", "new", "--quiet"], "--episodes without --resume", "judge"),
        (["train", "--resume", "run", "--episodes", "0"], "--episodes 0", "refuse"), (["train", "--resume", "run", "--episodes", "-1"], "--episodes -1", "refuse"),
        (["train", "--resume", "run", "--episodes", "2"], "--episodes below the trained episodes", "refuse"),
        (["train", "--resume", "run", "--episodes", "18446744073709551616"], "--episodes 2^64", "refuse"),
        ([*T, "--threads", "0"], "--threads 0", "judge"), ([*T, "--threads", "100000"], "--threads 100000", "judge"),
        ([*T, "--threads", "-1"], "--threads -1", "refuse"), ([*T, "--demos", "-1"], "--demos -1", "refuse"),
        ([*T, "--demos", "18446744073709551615"], "--demos u64::MAX", "refuse"), (["train", "--resume", "nosuch"], "--resume a missing folder", "refuse"),
        (["train", "--resume", car], "--resume a file", "refuse"), (["train", "--resume", "run", "--seed", "5"], "--resume with --seed", "refuse"),
        (["train", car, "--resume", "run"], "--resume with a scenario", "refuse"), ([*T, "--preset", "nosuch.toml"], "missing preset", "refuse"),
        ([*T, "--preset", car], "a scenario as preset", "refuse"), (["train", car, "--set", "train.episodes=2", "--out", "/dev/null/x", "--quiet"], "--out under /dev/null", "unwritable"),
        (["train", car, "--set", "train.episodes=2", "--out", "", "--quiet"], "--out ''", "refuse"),
        (["train", car, "--set", "train.episodes=2", "--out", "run", "--quiet"], "--out an existing run folder", "refuse"),
        (["train", car, "--set", "train.episodes=2", "--out", "set", "--quiet"], "--out a demonstration set", "refuse"),
        ([*T, "--record-every", "-1"], "--record-every -1", "refuse"), (["train"], "train without a scenario", "refuse"),
        (["eval", "run", "--episodes", "0"], "eval --episodes 0", "judge"), (["eval", "run", "--episodes", "-1"], "eval --episodes -1", "refuse"),
        (["eval", "run", "--episodes", "1", "--seed", "18446744073709551615"], "eval seed u64::MAX", "refuse"),
        (["eval", "nosuch"], "eval a missing folder", "refuse"), (["eval", car], "eval a file", "refuse"),
        (["eval", "run/checkpoint", "--episodes", "1"], "eval the checkpoint folder", "accept"), (["eval", "set", "--episodes", "1"], "eval a demonstration set", "refuse"),
        (["experiment", "scenarios/experiments/po_mountain_car_demos.toml", "--jobs", "0", "--list", "--runs", "runs"], "--jobs 0", "judge"),
        (["experiment", "scenarios/experiments/po_mountain_car_demos.toml", "--run", "999999", "--runs", "runs"], "--run past the plan", "refuse"),
        (["experiment", "scenarios/experiments/po_mountain_car_demos.toml", "--run", "-1", "--runs", "runs"], "--run -1", "refuse"),
        (["experiment", "scenarios/experiments/po_mountain_car_demos.toml", "--submit", "--runs", "runs"], "--submit without --slurm", "refuse"),
        (["experiment", car, "--list", "--runs", "runs"], "a scenario as experiment", "refuse"),
        (["experiment", "scenarios/experiments/po_mountain_car_demos.toml", "--list", "--runs", "/dev/null/x"], "--runs under /dev/null", "judge"),
        (["demos", "record", "--scenario", car, "--source", "scripted", "--episodes", "0", "--out", "s0"], "record --episodes 0", "judge"),
        (["demos", "record", "--scenario", car, "--source", "scripted", "--episodes", "-1", "--out", "s0"], "record --episodes -1", "refuse"),
        (["demos", "record", "--scenario", car, "--source", "nosuch", "--episodes", "1", "--out", "s0"], "unknown source", "refuse"),
        (["demos", "record", "--scenario", car, "--source", "scripted", "--episodes", "1", "--seed", "18446744073709551615", "--out", "s0"], "record seed u64::MAX", "refuse"),
        (["demos", "record", "--scenario", car, "--source", "scripted", "--episodes", "1", "--out", "run"], "record into a run folder", "refuse"),
        (["demos", "record", "--scenario", car, "--source", "scripted", "--episodes", "3", "--out", "set"], "record a different count into a set", "refuse"),
        (["demos", "record", "--scenario", car, "--source", "scripted", "--episodes", "1", "--out", "/dev/null/x"], "record under /dev/null", "unwritable"),
        (["demos", "info", "nosuch"], "info of a missing set", "refuse"), (["demos", "info", "run"], "info of a run folder", "refuse"),
        (["demos", "merge", "set", "set", "--out", "m"], "merge a set with itself", "judge"), (["demos", "merge", "set", "set", "--out", "set"], "merge onto an input", "refuse"),
        (["demos", "merge", "set", "v21", "--out", "m"], "merge v3.0 with v2.1", "judge"), (["demos", "convert", "set", "--out", "c"], "convert a v3.0 set", "refuse"),
        (["demos", "convert", "v21", "--out", "v21"], "convert onto its input", "refuse"), (["demos", "convert", "v21", "--out", "set"], "convert onto another set", "refuse"),
        (["demos", "replay", "set", "--episodes", "0"], "replay --episodes 0", "judge"), (["demos", "replay", "set", "--episodes", "99"], "replay more episodes than the set has", "judge"),
        (["bench", "nosuch"], "unknown bench", "refuse"),
    ]
    cases = []
    for argv, desc, expect in rows:
        cases.append(Case("cli", desc, argv, list(base_ops), watch=["run", "set", "v21"], expect="refuse" if expect == "unwritable" else expect,
                          unwritable=expect == "unwritable"))
    return cases


def gen_actions(rng: random.Random, n: int) -> list[Case]:
    pump = (ROOT / "scenarios" / "actions" / "po_mountain_car_pump.jsonl").read_bytes()
    fixed = [
        (b"[NaN]\n", "NaN (not JSON)", "refuse"), (b'["nan"]\n', 'the string "nan"', "refuse"), (b"[1e999]\n", "1e999", "refuse"),
        (b"[-1e999]\n", "-1e999", "refuse"), (b"[3.5e38]\n", "past f32", "refuse"), (b"[1e38]\n", "1e38 (a finite f32)", "judge"),
        (b"[]\n", "empty action", "refuse"), (b"[1, 2]\n", "two elements for one", "refuse"), (b"[[1]]\n", "nested", "refuse"),
        (b'["1"]\n', "a string element", "refuse"), (b"[true]\n", "a bool element", "refuse"), (b'{"a":1}\n', "an object", "refuse"),
        (b"1\n", "a bare number", "refuse"), (b"null\n", "null", "refuse"), (b" " * (1 << 20) + b"[0]\n", "1 MiB of spaces before [0]", "judge"),
        (b"[" + b",".join([b"0"] * 10000) + b"]\n", "10000 elements", "refuse"), (b"[1" + b"0" * 5000 + b"]\n", "a 5001-digit number", "refuse"),
        (b"[1e-400]\n", "1e-400 (underflows to 0)", "judge"), (b"[-0]\n", "-0", "accept"), (b"[0.5] x\n", "trailing garbage", "refuse"),
        (b"[0.5],\n", "trailing comma", "refuse"), (b"[" * 100000 + b"]" * 100000 + b"\n", "100000 nested arrays", "refuse"),
        (b"\xef\xbb\xbf[0]\n", "a byte-order mark", "judge"), (b"[0]\r\n[0]\r\n", "CRLF lines", "accept"), (b"\n\n[0]\n\n", "blank lines", "accept"),
        (b"", "an empty file", "accept"), (b"\x00\x01\x02\xff\xfe\n", "binary garbage", "refuse"), (b"[0.\xff]\n", "invalid UTF-8", "refuse"),
        (b"[0]" * 3 + b"\n", "three arrays on a line", "refuse"), (b"[0]\n" * 300, "300 lines past the 200-step episode", "accept"),
        (b"[1e308]\n", "1e308", "judge"), (b"[0.1e1]\n", "0.1e1", "accept"), (b"[+1]\n", "+1 (not JSON)", "refuse"), (b"[.5]\n", ".5 (not JSON)", "refuse"),
        (b"[0x1]\n", "hex", "refuse"), (b"[Infinity]\n", "Infinity", "refuse"), (b"[0]\n\x1b[2J\n", "an escape sequence line", "refuse"),
    ]
    cases = []
    for data, desc, expect in fixed:
        cmd = ["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "actions.jsonl"]
        if rng.random() < 0.2:
            cases.append(Case("actions", f"stdin: {desc}", cmd[:-1] + ["-"], [("tree", ROOT / "scenarios", "scenarios")], expect=expect, stdin=data))
        else:
            cases.append(Case("actions", desc, cmd, [("tree", ROOT / "scenarios", "scenarios"), ("write", "actions.jsonl", data)], expect=expect))
    touch = [(b"[0,0,0,0,0]\n", "5 elements for SequentialTouch's 6", "refuse"), (b"[0,0,0,0,0,0,0]\n", "7 elements", "refuse"),
             (b"[0,0,0,0,0,nan]\n", "nan element", "refuse"), (b"[1e30,1e30,1e30,1e30,1e30,1e30]\n" * 5, "1e30 x6 (clipped by the task)", "judge")]
    for data, desc, expect in touch:
        cases.append(Case("actions", f"SequentialTouch: {desc}", ["rollout", "--scenario", "scenarios/sequential_touch.toml", "--actions", "actions.jsonl"],
                          [("tree", ROOT / "scenarios", "scenarios"), ("write", "actions.jsonl", data)], expect=expect))
    while len(cases) < n:
        data = bytearray(pump)
        if rng.random() < 0.5:
            off = rng.randrange(len(data))
            x = rng.randrange(1, 256)
            data[off] ^= x
            desc = f"the pump file, byte {off} xor 0x{x:02x} ({pump[off:off + 1]!r} -> {bytes(data[off:off + 1])!r})"
            expect = "judge"
        else:
            off = rng.randrange(len(data))
            data = data[:off]
            desc = f"the pump file cut to {off} of {len(pump)} bytes"
            expect = "accept" if off == 0 or pump[off - 1:off] in (b"\n", b"]") else "judge"
        cases.append(Case("actions", desc, ["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "actions.jsonl"],
                          [("tree", ROOT / "scenarios", "scenarios"), ("write", "actions.jsonl", bytes(data))], expect=expect))
    return cases


CKPT_FILES = ["state.json", "manifest.json", "policy.safetensors", "policy_adam.safetensors", "srdn.safetensors", "target_srdn.safetensors",
              "value_adam.safetensors", "replay.bin"]
RUN_CMDS = {"resume": ["train", "--resume", "run", "--quiet"], "resume6": ["train", "--resume", "run", "--episodes", "8", "--quiet"],
            "eval": ["eval", "run", "--episodes", "1"]}


def run_case(base: str, fx: dict[str, Path], desc: str, ops: list[tuple], cmd: str, expect: str = "refuse", why: str = "") -> Case:
    argv = list(RUN_CMDS[cmd])
    return Case("run", f"{base}: {desc}", argv, [("tree", fx[base], "run"), *ops], watch=["run"], reader=cmd == "eval",
                resume="run" if cmd != "eval" else None, base=base, expect=expect, why=why)


def gen_runs(rng: random.Random, fx: dict[str, Path], n: int) -> list[Case]:
    cases = []
    cmds = list(RUN_CMDS)
    bases = ["run4", "killed"]
    for f in CKPT_FILES:
        for _ in range(3):
            frac, x = rng.random(), rng.randrange(1, 256)
            base, cmd = rng.choice(bases), rng.choice(cmds)
            cases.append(run_case(base, fx, f"checkpoint/{f}: byte at {frac:.3f} of the file xor 0x{x:02x}", [("flip", f"run/checkpoint/{f}", frac, x)], cmd))
        if f != "manifest.json":
            # The same flip with the manifest's hash brought up to date: only the file's own checks can tell.
            frac, x = rng.random(), rng.randrange(1, 256)
            cases.append(run_case("killed", fx, f"checkpoint/{f}: byte at {frac:.3f} xor 0x{x:02x}, manifest rehashed",
                                  [("flip", f"run/checkpoint/{f}", frac, x), ("rehash", "run/checkpoint")], rng.choice(["resume", "eval"]), "judge",
                                  "the manifest was rehashed: a flipped weight is undetectable, a flipped header or count is not"))
        for cmd in ("resume", "eval"):
            cases.append(run_case(rng.choice(bases), fx, f"checkpoint/{f} deleted", [("delete", f"run/checkpoint/{f}")], cmd))
        cases.append(run_case("killed", fx, f"checkpoint/{f} emptied", [("cut", f"run/checkpoint/{f}", 0.0)], rng.choice(cmds)))
        frac = rng.random()
        cases.append(run_case("killed", fx, f"checkpoint/{f} cut at {frac:.3f}", [("cut", f"run/checkpoint/{f}", frac)], rng.choice(cmds)))
        cases.append(run_case("killed", fx, f"checkpoint/{f} from another run (seed 1)", [("file", fx["other"] / "checkpoint" / f, f"run/checkpoint/{f}")], rng.choice(cmds)))
    for name in ("scenario.toml", "metrics.csv"):
        for cmd in ("resume", "eval"):
            cases.append(run_case(rng.choice(bases), fx, f"{name} deleted", [("delete", f"run/{name}")], cmd,
                                  "judge" if name == "metrics.csv" else "refuse", "rows before the checkpoint are lost" if name == "metrics.csv" else ""))
    for cmd in cmds:
        cases.append(run_case("killed", fx, "checkpoint/ deleted", [("delete", "run/checkpoint")], cmd, "judge", "README: a run with no checkpoint starts afresh"))
        cases.append(run_case("killed", fx, "the whole checkpoint of another run (seed 1)", [("delete", "run/checkpoint"), ("tree", fx["other"] / "checkpoint", "run/checkpoint")], cmd))
        cases.append(run_case("killed", fx, "the whole checkpoint of a twin run (same command, other run id)",
                              [("delete", "run/checkpoint"), ("tree", fx["twin"] / "checkpoint", "run/checkpoint")], cmd))
        cases.append(run_case("killed", fx, "scenario.toml of another run (seed 1)", [("file", fx["other"] / "scenario.toml", "run/scenario.toml")], cmd))
        cases.append(run_case("killed", fx, "metrics.csv of another run (seed 1)", [("file", fx["other"] / "metrics.csv", "run/metrics.csv")], cmd, "judge",
                              "the rows before the checkpoint are another run's"))
    # metrics.csv cut anywhere: past row 4 the resume recomputes, before it rows are gone.
    for _ in range(16):
        frac = rng.random()
        cases.append(run_case("killed", fx, f"metrics.csv cut at {frac:.3f} of its bytes", [("cut", "run/metrics.csv", frac)], rng.choice(["resume", "resume", "resume6", "eval"]), "judge",
                              "a resume may accept it only if no row before the checkpoint was cut (checked)"))
    for _ in range(4):
        frac, x = rng.random(), rng.randrange(1, 256)
        cases.append(run_case(rng.choice(bases), fx, f"metrics.csv byte at {frac:.3f} xor 0x{x:02x}", [("flip", "run/metrics.csv", frac, x)], rng.choice(["resume", "resume6"]), "judge"))
    cases.append(run_case("killed", fx, "metrics.csv: a row duplicated", [("sub", "run/metrics.csv", r"\n(2,[^\n]*)\n", r"\n\1\n\1\n", 1)], "resume", "refuse"))
    cases.append(run_case("killed", fx, "metrics.csv: rows 1 and 2 swapped", [("sub", "run/metrics.csv", r"\n(1,[^\n]*)\n(2,[^\n]*)\n", r"\n\2\n\1\n", 1)], "resume", "refuse"))
    cases.append(run_case("killed", fx, "metrics.csv: header renamed", [("sub", "run/metrics.csv", r"^episode,", "episodes,", 1)], "resume", "refuse"))
    cases.append(run_case("killed", fx, "metrics.csv: a return set to NaN", [("sub", "run/metrics.csv", r"\n(1,\d+,)[^,]+,", r"\n\1NaN,", 1)], "resume", "refuse"))
    # The header and body of scenario.toml.
    header_edits = [
        (r"; seed 0;", "; seed 1;", "header seed 0 -> 1"), (r"; run ([0-9a-f]+);", "; run 0000000000000000;", "header run id replaced"),
        (r"; run [0-9a-f]+;", ";", "header run id removed"), (r"^# readerlab [^\n]*\n", "", "header line removed"),
        (r"^# readerlab 0\.1\.0", "# readerlab 9.9.9", "header version 9.9.9"), (r"seed 0;", "seed 18446744073709551616;", "header seed 2^64"),
        (r"; run [0-9a-f]+;", "; run \x1b[2J;", "header run id an escape sequence"), (r"\ngamma = [^\n]*", "\ngamma = 0.98", "learner.gamma 0.99 -> 0.98"),
        (r"\ntime_limit = [^\n]*", "\ntime_limit = 51", "task.time_limit 50 -> 51"), (r"\nepisodes = [^\n]*", "\nepisodes = 7", "train.episodes (the budget) 6 -> 7"),
        (r"\n\[train\]", "\n# a comment\n[train]", "a comment added"), (r"$", "\n", "a newline added at the end"),
        (r"\nepisodes = [^\n]*", "\nepisodes = 2", "train.episodes below the checkpoint (2)"), (r"\nkind = [^\n]*", '\nkind = "mountain-car-continuous"', "task.kind changed"),
        (r"\nepisodes = [^\n]*", "\nepisodes = nan", "train.episodes = nan"),
    ]
    for pattern, repl, desc in header_edits:
        expect = "accept" if "budget" in desc else "judge" if "version" in desc or "newline" in desc or "comment" in desc else "refuse"
        cmd = rng.choice(cmds) if "budget" not in desc else "resume"
        cases.append(run_case("killed", fx, f"scenario.toml: {desc}", [("sub", "run/scenario.toml", pattern, repl, 1)], cmd, expect))
    state_edits = [
        (["episode"], "0"), (["episode"], "3"), (["episode"], "5"), (["episode"], "18446744073709551615"), (["episode"], "-1"),
        (["rows"], "3"), (["rows"], "6"), (["learning_steps"], "0"), (["learning_steps"], "18446744073709551615"), (["env_steps"], "1"),
        (["seed"], "1"), (["wall_time"], "-1"), (["wall_time"], "1e999"), (["streams"], "[]"), (["streams", 0], '"99999999999999999999999"'),
        (["demonstrations"], "0"), (["demonstrations"], "1000000"), (["version"], '"9.9.9"'), (["policy_hold", "held_at"], "3"),
        (["policy_hold", "recent"], "[1e999]"), (["episode"], DELETE), (["extra_key"], "1"),
    ]
    for path, raw in state_edits:
        rehash = rng.random() < 0.7
        desc = f"state.json {'/'.join(map(str, path))} {'removed' if raw is DELETE else '= ' + raw}" + (", manifest rehashed" if rehash else "")
        ops = [("json", "run/checkpoint/state.json", path, raw)] + ([("rehash", "run/checkpoint")] if rehash else [])
        expect = "judge" if path in (["wall_time"], ["version"], ["extra_key"]) else "refuse"
        why = "manifest rehashed: only the state's own checks can tell" if rehash else ""
        cases.append(run_case(rng.choice(bases), fx, desc, ops, rng.choice(cmds), expect, why))
    manifest_edits = [(["run_id"], '"0000000000000000"'), (["seed"], "1"), (["settings"], '"00000000000000000000000000000000"'),
                      (["files", "replay.bin"], '"' + "0" * 64 + '"'), (["files", "replay.bin"], DELETE), (["files", "extra.bin"], '"' + "0" * 64 + '"'),
                      (["files"], "{}"), (["run_id"], DELETE), (["seed"], "18446744073709551616")]
    for path, raw in manifest_edits:
        desc = f"manifest.json {'/'.join(path)} {'removed' if raw is DELETE else '= ' + raw}"
        cases.append(run_case(rng.choice(bases), fx, desc, [("json", "run/checkpoint/manifest.json", path, raw)], rng.choice(cmds)))
    # What a kill between renames leaves, and foreign files.
    junk = [
        ("checkpoint.partial/ with a half-written state.json", [("mkdir", "run/checkpoint.partial"), ("write", "run/checkpoint.partial/state.json", b'{"epi')], "accept"),
        ("checkpoint.old/ beside checkpoint/", [("tree", fx["run4"] / "checkpoint", "run/checkpoint.old")], "accept"),
        ("checkpoint/ renamed to checkpoint.old/ (kill between the renames)", [("rename", "run/checkpoint", "run/checkpoint.old")], "judge"),
        ("checkpoint.partial/ complete, checkpoint/ missing", [("rename", "run/checkpoint", "run/checkpoint.partial")], "judge"),
        ("a stray file in checkpoint/", [("write", "run/checkpoint/extra.bin", b"x")], "judge"),
        ("a stray metrics.csv.partial", [("write", "run/metrics.csv.partial", b"garbage")], "accept"),
        ("checkpoint/replay.bin a symlink to /dev/zero", [("delete", "run/checkpoint/replay.bin"), ("symlink", "/dev/zero", "run/checkpoint/replay.bin")], "refuse"),
        ("checkpoint/state.json a folder", [("delete", "run/checkpoint/state.json"), ("mkdir", "run/checkpoint/state.json")], "refuse"),
        ("scenario.toml a symlink to another run's", [("delete", "run/scenario.toml"), ("symlink", fx["other"] / "scenario.toml", "run/scenario.toml")], "refuse"),
        (".lock held by another process", [("lock", "run")], "refuse"),
    ]
    for desc, ops, expect in junk:
        for cmd in ("resume", "eval") if "lock" not in desc else ("resume", "resume6", "eval"):
            cases.append(run_case("killed", fx, desc, ops, cmd, expect if not (cmd == "eval" and "lock" in desc) else "judge",
                                  "a reader under a writer's lock" if "lock" in desc and cmd == "eval" else ""))
    # Unmutated bases: the reference for everything above.
    for base in bases:
        for cmd in cmds:
            cases.append(run_case(base, fx, "unmutated", [], cmd, "accept"))
    rng.shuffle(cases)
    return cases[:n] if n < len(cases) else cases


EP_META = "meta/episodes/chunk-000/file-000.parquet"
DATA = "data/chunk-000/file-000.parquet"


def demos_cmds(set_rel: str) -> dict[str, tuple[list[str], bool]]:
    car = "scenarios/po_mountain_car.toml"
    return {
        "info": (["demos", "info", set_rel], True), "info-json": (["demos", "info", set_rel, "--json"], True),
        "replay": (["demos", "replay", set_rel], True),
        "train": (["train", car, "--set", f"demos.path={{T}}/{set_rel}", "--set", "demos.count=2", "--set", "train.episodes=2", "--out", "run", "--quiet"], True),
        "merge": (["demos", "merge", set_rel, "other", "--out", "merged"], True),
        "record": (["demos", "record", "--scenario", car, "--source", "scripted", "--episodes", "2", "--out", set_rel], False),
    }


def gen_demos(rng: random.Random, fx: dict[str, Path], n: int, have_pyarrow: bool) -> list[Case]:
    cases = []
    info_edits = [
        (["fps"], "0"), (["fps"], "-1"), (["fps"], "1e308"), (["fps"], "29"), (["fps"], "31"), (["fps"], '"30"'), (["fps"], "null"), (["fps"], "1e999"),
        (["total_episodes"], "0"), (["total_episodes"], "1"), (["total_episodes"], "3"), (["total_episodes"], "-1"), (["total_episodes"], "1000000000000000"),
        (["total_episodes"], "18446744073709551615"), (["total_frames"], "209"), (["total_frames"], "211"), (["total_tasks"], "0"), (["total_tasks"], "2"),
        (["chunks_size"], "0"), (["chunks_size"], "1"), (["data_files_size_in_mb"], "0"), (["codebase_version"], '"v2.1"'), (["codebase_version"], '"v9.9"'),
        (["codebase_version"], '""'), (["splits", "train"], '"0:5"'), (["data_path"], '"../../outside/{chunk_index}.parquet"'), (["data_path"], '"/etc/passwd"'),
        (["features", "observation.state", "shape"], "[2]"), (["features", "observation.state", "names"], '["velocity"]'),
        (["features", "observation.state", "dtype"], '"float64"'), (["features", "action"], DELETE), (["features", "next.reward", "dtype"], '"float32"'),
        (["readerlab", "action_low"], "[2.0]"), (["readerlab", "action_high"], "[-2.0]"), (["readerlab", "action_low"], "[]"), (["readerlab", "action_high"], "[1e999]"),
        (["readerlab", "observation_low"], "[0.0, 0.0]"), (["readerlab", "time_limit"], "0"), (["readerlab", "time_limit"], "1"), (["readerlab", "time_limit"], "104"),
        (["readerlab", "time_limit"], "18446744073709551615"), (["readerlab", "control_period"], "0"), (["readerlab", "control_period"], "-1"),
        (["readerlab", "control_period"], "1e-300"), (["readerlab", "task"], '"sequential-touch"'), (["readerlab", "task"], '"nosuch"'),
        (["readerlab", "format_version"], "1"), (["readerlab", "format_version"], "3"), (["readerlab", "source"], '"keyboard"'), (["readerlab", "seed"], "-1"),
        (["readerlab", "seed"], "18446744073709551615"), (["readerlab", "scenario"], '"[task\\nbroken"'), (["readerlab", "scenario"], '""'),
        (["readerlab", "crate_version"], '"9.9.9"'), (["readerlab"], DELETE),
    ]
    accept_info = {("readerlab", "crate_version"), ("readerlab", "source")}
    for path, raw in info_edits:
        cmd = rng.choice(["info", "info", "info-json", "replay", "train", "merge", "record"])
        argv, reader = demos_cmds("set")[cmd]
        desc = f"meta/info.json {'/'.join(path)} {'removed' if raw is DELETE else '= ' + raw}"
        expect = "judge" if tuple(path) in accept_info else "refuse"
        cases.append(Case("demos", desc, argv, [("tree", ROOT / "scenarios", "scenarios"), ("tree", fx["set"], "set"), ("tree", fx["set_reach"], "other"),
                                                 ("json", "set/meta/info.json", path, raw)], watch=["set"], reader=reader, expect=expect))
    files = [("meta/info.json", 2), (EP_META, 6), (DATA, 6), ("meta/tasks.parquet", 2), ("meta/stats.json", 2)]
    for f, k in files:
        for _ in range(k):
            frac, x = rng.random(), rng.randrange(1, 256)
            cmd = rng.choice(list(demos_cmds("set")))
            argv, reader = demos_cmds("set")[cmd]
            cases.append(Case("demos", f"{f}: byte at {frac:.3f} xor 0x{x:02x}", argv, [("tree", ROOT / "scenarios", "scenarios"), ("tree", fx["set"], "set"),
                              ("tree", fx["set_reach"], "other"), ("flip", f"set/{f}", frac, x)], watch=["set"], reader=reader, expect="judge"))
        for frac in (0.0, rng.random()):
            cmd = rng.choice(list(demos_cmds("set")))
            argv, reader = demos_cmds("set")[cmd]
            cases.append(Case("demos", f"{f}: cut at {frac:.3f}", argv, [("tree", ROOT / "scenarios", "scenarios"), ("tree", fx["set"], "set"),
                              ("tree", fx["set_reach"], "other"), ("cut", f"set/{f}", frac)], watch=["set"], reader=reader, expect="refuse"))
        cmd = rng.choice(list(demos_cmds("set")))
        argv, reader = demos_cmds("set")[cmd]
        cases.append(Case("demos", f"{f} deleted", argv, [("tree", ROOT / "scenarios", "scenarios"), ("tree", fx["set"], "set"), ("tree", fx["set_reach"], "other"),
                          ("delete", f"set/{f}")], watch=["set"], reader=reader, expect="judge" if cmd == "record" else "refuse",
                          why="record may rebuild what a kill left" if cmd == "record" else ""))
    for f in (DATA, EP_META):
        cmd = rng.choice(["info", "train", "replay"])
        argv, reader = demos_cmds("set")[cmd]
        cases.append(Case("demos", f"{f} of SequentialReach's set", argv, [("tree", ROOT / "scenarios", "scenarios"), ("tree", fx["set"], "set"),
                          ("tree", fx["set_reach"], "other"), ("file", fx["set_reach"] / f, f"set/{f}")], watch=["set"], reader=reader))
    if have_pyarrow:
        edits = [(EP_META, "length", 0, 104), (EP_META, "length", 0, 0), (EP_META, "dataset_from_index", 1, 104), (EP_META, "dataset_to_index", 1, 209),
                 (EP_META, "dataset_to_index", 1, 10**15), (EP_META, "episode_index", 1, 0), (EP_META, "episode_index", 1, 5), (EP_META, "return", 0, 1e9),
                 (EP_META, "return", 0, float("nan")), (EP_META, "success", 0, False), (EP_META, "stage", 0, 0), (EP_META, "terminated", 0, False),
                 (EP_META, "truncated", 0, True), (EP_META, "seed", 0, 5), (EP_META, "data/file_index", 0, 1),
                 (EP_META, "data/chunk_index", 0, 7), (EP_META, "tasks", 0, ["another task"]),
                 (DATA, "next.reward", 3, float("nan")), (DATA, "next.reward", 3, 1e300), (DATA, "action", 3, float("inf")), (DATA, "observation.state", 3, float("nan")),
                 (DATA, "timestamp", 3, 99.0), (DATA, "frame_index", 3, 7), (DATA, "episode_index", 3, 1), (DATA, "index", 3, 0), (DATA, "next.done", 3, True),
                 (DATA, "next.truncated", 104, True), (DATA, "task_index", 3, 1), (DATA, "next.observation.state", 3, float("nan")), (DATA, "next.reward", 104, 0.0)]
        for f, col, row, value in edits:
            cmd = rng.choice(["info", "info-json", "replay", "train", "merge"])
            argv, reader = demos_cmds("set")[cmd]
            expect = "refuse"
            cases.append(Case("demos", f"{f}: {col}[{row}] = {value!r}", argv, [("tree", ROOT / "scenarios", "scenarios"), ("tree", fx["set"], "set"),
                              ("tree", fx["set_reach"], "other"), ("parquet", f"set/{f}", col, row, value)], watch=["set"], reader=reader, expect=expect))
    for cmd in demos_cmds("set"):
        argv, reader = demos_cmds("set")[cmd]
        cases.append(Case("demos", "unmutated", argv, [("tree", ROOT / "scenarios", "scenarios"), ("tree", fx["set"], "set"), ("tree", fx["set_reach"], "other")],
                          watch=["set"], reader=reader, expect="accept"))
    rng.shuffle(cases)
    return cases[:n] if n < len(cases) else cases


def gen_v21(rng: random.Random, fx: dict[str, Path], n: int) -> list[Case]:
    car = "scenarios/po_mountain_car.toml"
    cmds = {"convert": (["demos", "convert", "v21", "--out", "converted"], True), "info": (["demos", "info", "v21"], True),
            "train": (["train", car, "--set", "demos.path={T}/v21", "--set", "demos.count=2", "--set", "train.episodes=2", "--out", "run", "--quiet"], True)}
    ops0 = [("tree", ROOT / "scenarios", "scenarios"), ("tree", fx["v21"], "v21")]
    cases = []
    jsonl_edits = [
        (r'"length":\s*\d+', '"length": 0', "episodes.jsonl: first length 0"), (r'"length":\s*\d+', '"length": 18446744073709551615', "episodes.jsonl: first length u64::MAX"),
        (r'"episode_index":\s*1', '"episode_index": 0', "episodes.jsonl: episode_index 1 -> 0"), (r'"return":\s*[-0-9.e]+', '"return": 1e999', "episodes.jsonl: return 1e999"),
        (r'"return":\s*[-0-9.e]+', '"return": 5.0', "episodes.jsonl: return edited"), (r'"success":\s*(true|false)', '"success": "yes"', "episodes.jsonl: success a string"),
        (r'"seed":\s*\d+', '"seed": -1', "episodes.jsonl: seed -1"), (r"\n(.)", r"\n\n\1", "episodes.jsonl: a blank line"), (r"\}\s*$", "}\n{", "episodes.jsonl: a cut last line"),
        (r"^", "[1]\n", "episodes.jsonl: a JSON array first"),
    ]
    for pattern, repl, desc in jsonl_edits:
        cmd = rng.choice(list(cmds))
        argv, reader = cmds[cmd]
        cases.append(Case("demos-v2.1", desc, argv, [*ops0, ("sub", "v21/meta/episodes.jsonl", pattern, repl, 1)], watch=["v21"], reader=reader,
                          expect="judge" if "blank" in desc else "refuse"))
    files = sorted(p.relative_to(fx["v21"]).as_posix() for p in fx["v21"].rglob("*") if p.is_file())
    while len(cases) < n:
        f = rng.choice(files)
        cmd = rng.choice(list(cmds))
        argv, reader = cmds[cmd]
        r = rng.random()
        if r < 0.5:
            frac, x = rng.random(), rng.randrange(1, 256)
            cases.append(Case("demos-v2.1", f"{f}: byte at {frac:.3f} xor 0x{x:02x}", argv, [*ops0, ("flip", f"v21/{f}", frac, x)], watch=["v21"], reader=reader))
        elif r < 0.8:
            frac = rng.random()
            cases.append(Case("demos-v2.1", f"{f}: cut at {frac:.3f}", argv, [*ops0, ("cut", f"v21/{f}", frac)], watch=["v21"], reader=reader, expect="refuse"))
        else:
            cases.append(Case("demos-v2.1", f"{f} deleted", argv, [*ops0, ("delete", f"v21/{f}")], watch=["v21"], reader=reader, expect="refuse"))
    return cases


def have_pyarrow() -> bool:
    import importlib.util
    return importlib.util.find_spec("pyarrow") is not None


def catalogue(seed: int, fx: dict[str, Path]) -> list[Case]:
    def rng(kind: str) -> random.Random:
        return random.Random(f"{seed}:{kind}")
    groups = [
        gen_scenarios(rng("scenario"), 400), gen_presets(rng("preset"), 40), gen_experiments(rng("experiment"), 120), gen_sets(rng("set"), 160),
        gen_cli(fx), gen_actions(rng("actions"), 90), gen_runs(rng("run"), fx, 1000), gen_demos(rng("demos"), fx, 1000, True),
        gen_v21(rng("v21"), fx, 60),
    ]
    cases = []
    for group in groups:
        for i, case in enumerate(group):
            case.id = f"{case.kind}-{i:04d}"
            cases.append(case)
    # Without pyarrow the parquet edits are left out after numbering, so every id means one case.
    if not have_pyarrow():
        cases = [c for c in cases if not any(op[0] == "parquet" for op in c.ops)]
    return cases


def sample(cases: list[Case], limit: int, seed: int = 41) -> list[Case]:
    """`limit` cases drawn in turn from every input kind (at random within a kind, from `seed`), so a
    short run covers every kind."""
    by_kind = collections.OrderedDict()
    for c in cases:
        by_kind.setdefault(c.kind, []).append(c)
    rng = random.Random(f"{seed}:sample")
    for kind, group in by_kind.items():
        rng.shuffle(group)
        by_kind[kind] = collections.deque(group)
    picked = []
    while len(picked) < limit and any(by_kind.values()):
        for q in by_kind.values():
            if q and len(picked) < limit:
                picked.append(q.popleft())
    order = {c.id: i for i, c in enumerate(cases)}
    return sorted(picked, key=lambda c: order[c.id])


# ---------------------------------------------------------------------------------------------
# Running a case


def apply_ops(case_dir: Path, ops: list[tuple]) -> list:
    held = []
    for op in ops:
        kind = op[0]
        if kind == "tree":
            shutil.copytree(op[1], case_dir / op[2], symlinks=True, dirs_exist_ok=True)
        elif kind == "file":
            shutil.copyfile(op[1], case_dir / op[2])
        elif kind == "write":
            p = case_dir / op[1]
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(op[2])
        elif kind == "flip":
            p = case_dir / op[1]
            data = bytearray(p.read_bytes())
            if data:
                off = min(int(op[2] * len(data)), len(data) - 1)
                data[off] ^= op[3]
            p.write_bytes(bytes(data))
        elif kind == "cut":
            p = case_dir / op[1]
            data = p.read_bytes()
            p.write_bytes(data[: int(op[2] * len(data))])
        elif kind == "cut_at":
            p = case_dir / op[1]
            p.write_bytes(p.read_bytes()[: op[2]])
        elif kind == "delete":
            p = case_dir / op[1]
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            elif p.exists() or p.is_symlink():
                p.unlink()
        elif kind == "rename":
            (case_dir / op[1]).rename(case_dir / op[2])
        elif kind == "mkdir":
            (case_dir / op[1]).mkdir(parents=True, exist_ok=True)
        elif kind == "symlink":
            (case_dir / op[2]).symlink_to(op[1])
        elif kind == "sub":
            p = case_dir / op[1]
            text = p.read_text(encoding="utf-8", errors="surrogateescape")
            p.write_text(re.sub(op[2], op[3], text, count=op[4], flags=re.S if op[2].startswith("^#") else 0), encoding="utf-8", errors="surrogateescape")
        elif kind == "json":
            p = case_dir / op[1]
            doc = json.loads(p.read_text())
            node = doc
            for k in op[2][:-1]:
                node = node[k]
            last = op[2][-1]
            if op[3] is DELETE:
                node.pop(last, None)
                p.write_text(json.dumps(doc, indent=2))
            else:
                node[last] = "@@RAW@@"
                p.write_text(json.dumps(doc, indent=2).replace('"@@RAW@@"', op[3], 1))
        elif kind == "rehash":
            d = case_dir / op[1]
            manifest = json.loads((d / "manifest.json").read_text())
            for name in manifest["files"]:
                if (d / name).is_file():
                    manifest["files"][name] = hashlib.sha256((d / name).read_bytes()).hexdigest()
            (d / "manifest.json").write_text(json.dumps(manifest, indent=2))
        elif kind == "parquet":
            edit_parquet(case_dir / op[1], op[2], op[3], op[4])
        elif kind == "lock":
            # As a writer holds it: exclusively, its pid inside.
            f = open(case_dir / op[1] / ".lock", "w")
            fcntl.flock(f, fcntl.LOCK_EX)
            f.write(str(os.getpid()))
            f.flush()
            held.append(f)
        else:
            raise ValueError(f"unknown op {kind}")
    return held


def edit_parquet(path: Path, column: str, row: int, value) -> None:
    """Set one value of a parquet file, keeping its schema and its row groups (one per episode)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    f = pq.ParquetFile(path)
    groups = [f.read_row_group(i) for i in range(f.num_row_groups)]
    start = 0
    for gi, t in enumerate(groups):
        if start <= row < start + t.num_rows:
            i = t.schema.get_field_index(column)
            values = t.column(i).to_pylist()
            old = values[row - start]
            # A list column (a vector observation or action) takes the value in its first element.
            values[row - start] = [value] + old[1:] if isinstance(old, list) and not isinstance(value, list) else value
            groups[gi] = t.set_column(i, t.schema.field(i), pa.array(values, type=t.schema.field(i).type))
        start += t.num_rows
    schema = f.schema_arrow
    with pq.ParquetWriter(path, schema, compression="snappy") as w:
        for t in groups:
            w.write_table(t.cast(schema))


def snapshot(case_dir: Path, watch: list[str]) -> dict[str, str]:
    snap = {}
    for w in watch:
        root = case_dir / w
        if not root.exists():
            continue
        for dirpath, dirnames, filenames in os.walk(root):
            for name in filenames + [d for d in dirnames if os.path.islink(os.path.join(dirpath, d))]:
                p = Path(dirpath) / name
                rel = p.relative_to(case_dir).as_posix()
                if name == ".lock":
                    continue
                if p.is_symlink():
                    snap[rel] = "link:" + os.readlink(p)
                elif p.is_file():
                    snap[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
            dirnames[:] = [d for d in dirnames if not os.path.islink(os.path.join(dirpath, d))]
    return snap


def metrics_rows(path: Path) -> list[str]:
    if not path.is_file():
        return []
    lines = path.read_bytes().decode("utf-8", "replace").split("\n")
    return lines[1:] if lines else []


CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f\u202a-\u202e\u2066-\u2069]")


def limit_memory(mb: int):
    def set_limit():
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (mb << 20, mb << 20))
    return set_limit


def run_one(case: Case, binary: Path, work: Path, timeout: float, fx_runs: dict[str, list[str]], ckpt: dict[str, int], memory_mb: int, keep: bool) -> Result:
    case_dir = work / "cases" / case.id
    if case_dir.exists():
        shutil.rmtree(case_dir)
    case_dir.mkdir(parents=True)
    held = apply_ops(case_dir, case.ops)
    before = snapshot(case_dir, case.watch)
    before_rows = metrics_rows(case_dir / case.resume / "metrics.csv") if case.resume else []
    err_path = work / "cases" / f"{case.id}.stderr"
    start = time.monotonic()
    timed_out = False
    with open(err_path, "wb") as err:
        argv = [str(binary), *(a.replace("{T}", str(case_dir)) for a in case.argv)]
        p = subprocess.Popen(argv, cwd=case_dir, stdin=subprocess.PIPE if case.stdin is not None else subprocess.DEVNULL,
                             stdout=subprocess.DEVNULL, stderr=err, start_new_session=True, preexec_fn=limit_memory(memory_mb) if memory_mb else None)
        try:
            if case.stdin is not None:
                try:
                    p.stdin.write(case.stdin)
                    p.stdin.close()
                except BrokenPipeError:
                    pass
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    seconds = time.monotonic() - start
    for f in held:
        f.close()
    rc = p.returncode
    raw = err_path.read_bytes()
    err_path.unlink()
    text = raw.decode("utf-8", "replace")
    lines = [line for line in text.split("\n") if line != ""] if text else []
    first = lines[0] if lines else ""
    # The line that says what went wrong: the first `error: ` line, else the last line.
    error = next((line for line in lines if line.startswith("error: ")), lines[-1] if lines else "")
    contract = []
    # Classify by the exit-code contract.
    if timed_out:
        cls = "TIMEOUT"
    elif rc == 0:
        cls = "OK-ACCEPTED"
    elif rc in (70, 101):
        cls = "BUG"
    elif rc < 0 or rc in (134, 137):
        cls = "ABORT"
    elif rc == 2 and len(lines) == 1 or rc == 1 and case.unwritable and len(lines) == 1:
        cls = "OK-REFUSED"
    else:
        cls = "OTHER"
    if rc in (1, 2) and lines:
        if not error.startswith("error: "):
            contract.append("no line starts with `error: `")
        if len(lines) > 1:
            contract.append(f"{len(lines)} lines on stderr where the contract is one")
        if len(error) > 450:
            contract.append(f"the error line has {len(error)} characters")
        if CONTROL.search(text):
            contract.append("raw control characters on stderr")
    after = snapshot(case_dir, case.watch)
    data_lost, leftovers = [], []
    refused = timed_out or rc != 0
    if case.watch and (refused or case.reader):
        for rel, digest in before.items():
            if rel not in after:
                data_lost.append(f"{rel} removed")
            elif after[rel] != digest:
                data_lost.append(f"{rel} changed")
    for rel in sorted(set(after) - set(before)):
        # A reader makes nothing; a writer, whatever its exit, leaves no temporaries behind.
        if case.reader or re.search(r"partial|\.old|\.tmp|~$", rel):
            leftovers.append(rel)
    if case.resume and not refused:
        # Rows up to the checkpoint are never recomputed: they stay as the unmutated run wrote them.
        n = ckpt[case.base]
        base_rows = fx_runs[case.base][:n]
        out_rows = metrics_rows(case_dir / case.resume / "metrics.csv")[:n]
        if out_rows != base_rows:
            if before_rows[:n] == base_rows:
                data_lost.append(f"metrics.csv rows 1-{n} (before the checkpoint) rewritten by the resume")
            else:
                case.expect, case.why = "refuse", f"metrics.csv rows 1-{n} (before the checkpoint) differ from the run's after the accepted resume"
    silent = ""
    if cls == "OK-ACCEPTED":
        silent = {"accept": "benign", "refuse": "SUSPICIOUS", "judge": "judge"}[case.expect]
    if timed_out and case.slow_ok:
        silent = "slow"  # a valid large budget; reported with the timeouts, marked so
    if not keep:
        shutil.rmtree(case_dir, ignore_errors=True)
    return Result(case, cls, None if timed_out else rc, seconds, len(lines), first, error, data_lost, leftovers, contract, silent)


# ---------------------------------------------------------------------------------------------
# The report


def md(text: str, n: int = 240) -> str:
    return short(text, n).replace("|", "\\|").replace("`", "'")


def shell_quote(argv: list[str]) -> str:
    import shlex
    return " ".join(shlex.quote(a.encode("utf-8", "surrogateescape").decode("latin-1") if any(0xDC80 <= ord(c) <= 0xDCFF for c in a) else a) if len(a) < 200
                    else shlex.quote(a[:60] + "…") for a in argv)


def command_text(case: Case) -> str:
    return "readerlab " + shell_quote(case.argv) + (" < (stdin)" if case.stdin is not None else "")


def normalise(line: str) -> str:
    line = re.sub(r"/[^\s:'\"`]+", "PATH", line)
    line = re.sub(r"\d+(\.\d+)?(e[-+]?\d+)?", "N", line)
    return line[:160]


def report(results: list[Result], args, seconds: float, fx_note: str) -> str:
    out = []
    total = len(results)
    count = collections.Counter(r.cls for r in results)
    lost = [r for r in results if r.data_lost]
    left = [r for r in results if r.leftovers]
    out.append("# Adversarial input catalogue\n")
    out.append(f"`python3 tools/adversarial_catalogue.py --seed {args.seed}{' --limit ' + str(args.limit) if args.limit else ''} --jobs {args.jobs} "
               f"--timeout {args.timeout:g}` against `{args.bin}`: {total} cases in {seconds:.0f} s. {fx_note}\n")
    out.append("Each case is one mutated input in a fresh folder and one readerlab command; the classes are the exit-code contract "
               "of the README's \"Failure behaviour\" (OK-REFUSED: exit 2 with one stderr line, or exit 1 with one line where the case's "
               "output cannot be written; OK-ACCEPTED: exit 0; BUG: 70 or 101; ABORT: 134, 137 or a signal; TIMEOUT; OTHER). "
               "Data lost: a refused command (or any reading command) changed or removed a file of the run folder or set it was given, "
               "or an accepted resume changed metrics rows before the checkpoint. `{T}` in a command is the case's folder, where it runs. "
               "Reproduce one case, keeping its folder: "
               f"`python3 tools/adversarial_catalogue.py --seed {args.seed} --case ID --keep`.\n")
    out.append("## Summary\n")
    out.append("| class | " + " | ".join(KINDS) + " | all |")
    out.append("|---" * (len(KINDS) + 2) + "|")
    for cls in CLASSES:
        row = [sum(1 for r in results if r.cls == cls and r.case.kind == k) for k in KINDS]
        out.append(f"| {cls} | " + " | ".join(map(str, row)) + f" | {count[cls]} |")
    out.append("| **cases** | " + " | ".join(str(sum(1 for r in results if r.case.kind == k)) for k in KINDS) + f" | {total} |")
    suspicious = [r for r in results if r.silent == "SUSPICIOUS"]
    out.append("")
    out.append(f"- panics (BUG): {count['BUG']}; aborts: {count['ABORT']}; timeouts: {count['TIMEOUT']} "
               f"({sum(1 for r in results if r.cls == 'TIMEOUT' and r.silent == 'slow')} of them a valid large budget); other: {count['OTHER']}")
    out.append(f"- data lost: {len(lost)}; leftover temporaries: {len(left)}; malformed error lines: {sum(1 for r in results if r.contract)}")
    out.append(f"- silent (exit 0) cases: {count['OK-ACCEPTED']}, of which {len(suspicious)} suspicious, "
               f"{sum(1 for r in results if r.silent == 'judge')} to judge, {sum(1 for r in results if r.silent == 'benign')} benign\n")

    def case_block(r: Result) -> str:
        rc = "timeout" if r.rc is None else str(r.rc)
        lines = [f"- **{r.case.id}** ({r.case.kind}) {md(r.case.mutation)}  ", f"  `{md(command_text(r.case), 400)}`  ",
                 f"  exit {rc} after {r.seconds:.1f} s, {r.stderr_lines} stderr line(s)" + (f", first: `{md(r.first_line, 300)}`" if r.first_line else "") + "  "]
        if r.error_line and r.error_line != r.first_line:
            lines.append(f"  {'last' if r.rc == 0 else 'error'} line: `{md(r.error_line, 300)}`  ")
        if r.data_lost:
            lines.append("  data lost: " + md("; ".join(r.data_lost), 300) + "  ")
        if r.leftovers:
            lines.append("  left behind: " + md(", ".join(r.leftovers), 300) + "  ")
        if r.contract:
            lines.append("  contract: " + md("; ".join(r.contract)) + "  ")
        if r.silent == "slow":
            lines.append("  (a valid large budget: slow, not hung)  ")
        lines.append(f"  reproduce: `python3 tools/adversarial_catalogue.py --seed {args.seed} --case {r.case.id} --keep`")
        return "\n".join(lines)

    out.append("## Findings\n")
    out.append("Each case is listed once, under the first heading it belongs to; cases alike (same input kind, same error line with "
               "numbers and paths left out) are grouped under the first of them.\n")
    listed = set()
    sections = [
        ("BUG (panics)", lambda r: r.cls == "BUG"), ("ABORT", lambda r: r.cls == "ABORT"), ("TIMEOUT", lambda r: r.cls == "TIMEOUT"),
        ("Data lost", lambda r: bool(r.data_lost)), ("OTHER (multi-line errors, unexpected exit codes)", lambda r: r.cls == "OTHER"),
        ("Leftover temporaries", lambda r: bool(r.leftovers)), ("Malformed error lines", lambda r: bool(r.contract)),
        ("Suspicious silent cases", lambda r: r.silent == "SUSPICIOUS"),
    ]
    for title, belongs in sections:
        rs = [r for r in results if belongs(r) and r.case.id not in listed]
        listed.update(r.case.id for r in rs)
        out.append(f"### {title}: {len(rs)}\n")
        if not rs:
            out.append("None.\n")
            continue
        groups = collections.OrderedDict()
        for r in rs:
            # Data lost groups by what was lost and the command (one cause); the rest by error line.
            if r.data_lost:
                key = (r.case.kind, tuple(r.case.argv), tuple(sorted(normalise(x) for x in r.data_lost)))
            else:
                key = (r.case.kind, r.case.argv[0], normalise(r.error_line))
            groups.setdefault(key, []).append(r)
        for g in groups.values():
            out.append(case_block(g[0]))
            if len(g) > 1:
                out.append(f"  and {len(g) - 1} more like it: " + "; ".join(f"{x.case.id} ({md(x.case.mutation, 80)})" for x in g[1:]))
        out.append("")
    out.append("## Silent cases (exit 0 on a mutated input)\n")
    out.append("Every case that exited with 0, with what exit 0 means for its mutation: **SUSPICIOUS** (the mutation changes meaning: "
               "a NaN, a wrong type, a damaged checkpoint, another run's file), judge (either may be right: a finite extreme that may be "
               "in the key's range, a flipped byte), benign (a valid input: a comment, the budget, an unmutated fixture).\n")
    out.append("| id | mutation | command | judgement |")
    out.append("|---|---|---|---|")
    order = {"SUSPICIOUS": 0, "judge": 1, "benign": 2}
    for r in sorted((r for r in results if r.cls == "OK-ACCEPTED"), key=lambda r: (order[r.silent], r.case.id)):
        why = f" ({md(r.case.why, 120)})" if r.case.why else ""
        out.append(f"| {r.case.id} | {md(r.case.mutation, 160)} | `{md(command_text(r.case), 160)}` | {r.silent}{why} |")
    out.append("")
    return "\n".join(out)


MARKER = "<!-- tools/adversarial_catalogue.py writes everything below this line -->"


def with_preface(out: Path, text: str) -> str:
    """The report, below the hand-written part of `out` when it has one (what is above MARKER),
    its headings a level down."""
    old = out.read_text() if out.is_file() else ""
    if MARKER not in old:
        return text
    lines = text.split("\n")
    lines[0] = "## The generated report"
    lines[1:] = ["#" + line if line.startswith("#") else line for line in lines[1:]]
    return old[: old.index(MARKER) + len(MARKER)] + "\n\n" + "\n".join(lines)


def summary_text(results: list[Result]) -> str:
    count = collections.Counter(r.cls for r in results)
    lost = sum(1 for r in results if r.data_lost)
    parts = [f"{c} {count[c]}" for c in CLASSES]
    return (f"{len(results)} cases: " + ", ".join(parts) + f"; data lost {lost}; silent {count['OK-ACCEPTED']} "
            f"({sum(1 for r in results if r.silent == 'SUSPICIOUS')} suspicious)")


def run_cases(cases: list[Case], fx: dict[str, Path], binary: Path, work: Path, jobs: int = 2, timeout: float = 60.0, memory_mb: int = 4096,
              keep: bool = False, progress: bool = False) -> list[Result]:
    """Run `cases` (from `catalogue`) `jobs` at a time, in the order given."""
    fx_runs = {k: metrics_rows(fx[k] / "metrics.csv") for k in ("run4", "killed")}
    ckpt = {k: checkpoint_episode(fx[k]) for k in ("run4", "killed")}
    start = time.monotonic()

    def one(c: Case) -> Result:
        return run_one(c, binary, work, timeout, fx_runs, ckpt, memory_mb, keep)

    results = []
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        for r in pool.map(one, cases):
            results.append(r)
            if not progress:
                continue
            done = len(results)
            if r.cls in ("BUG", "ABORT", "TIMEOUT", "OTHER") or r.data_lost:
                print(f"[{done}/{len(cases)}] {r.case.id} {r.cls}{' DATA-LOST' if r.data_lost else ''}: {short(r.case.mutation, 80)}: {short(r.error_line, 120)}",
                      file=sys.stderr)
            elif done % 100 == 0:
                print(f"[{done}/{len(cases)}] {time.monotonic() - start:.0f} s", file=sys.stderr)
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", type=Path, default=Path(os.environ.get("READERLAB_BIN", ROOT / "target" / "debug" / "readerlab")))
    ap.add_argument("--seed", type=int, default=41)
    ap.add_argument("--limit", type=int, default=0, help="run this many cases, taken in turn from every input kind (0: all)")
    ap.add_argument("--out", type=Path, help="write the markdown report here")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds per case")
    ap.add_argument("--memory-mb", type=int, default=4096, help="address-space limit of each readerlab process (0: none)")
    ap.add_argument("--case", action="append", default=[], help="run only this case id (repeatable)")
    ap.add_argument("--kind", action="append", default=[], help="run only cases of this input kind (repeatable)")
    ap.add_argument("--keep", action="store_true", help="keep the case folders (printed)")
    ap.add_argument("--work", type=Path, help="working folder (default: a temporary one, removed at the end)")
    ap.add_argument("--list", action="store_true", help="list the cases and stop")
    ap.add_argument("--verbose", action="store_true", help="print every case's result")
    args = ap.parse_args(argv)
    args.bin = args.bin.resolve()
    if not args.bin.is_file():
        print(f"error: no readerlab binary at {args.bin} (cargo build -p readerlab, or --bin)", file=sys.stderr)
        return 3
    work = args.work.resolve() if args.work else Path(tempfile.mkdtemp(prefix="readerlab-catalogue-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        try:
            fx = build_fixtures(args.bin, work)
        except RuntimeError as e:
            print(f"error: {e}", file=sys.stderr)
            return 3
        cases = catalogue(args.seed, fx)
        if args.case:
            wanted = set(args.case)
            cases = [c for c in cases if c.id in wanted]
        if args.kind:
            cases = [c for c in cases if c.kind in set(args.kind)]
        if args.limit:
            cases = sample(cases, args.limit, args.seed)
        if args.list:
            for c in cases:
                print(f"{c.id}\t{short(c.mutation, 100)}\t{command_text(c)[:160]}")
            return 0
        start = time.monotonic()
        results = run_cases(cases, fx, args.bin, work, args.jobs, args.timeout, args.memory_mb, args.keep, progress=True)
        seconds = time.monotonic() - start
        pa_note = "" if have_pyarrow() else "pyarrow is not installed: the cases that edit values inside parquet files were left out."
        text = report(results, args, seconds, pa_note)
        if args.out:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            args.out.write_text(with_preface(args.out, text))
        if args.case or args.verbose:
            for r in results:
                print(f"{r.case.id}\t{r.cls}\texit {'timeout' if r.rc is None else r.rc}\t{short(r.case.mutation, 100)}\t{command_text(r.case)}\t"
                      f"{short(r.error_line, 300)}" + (f"\tDATA LOST: {'; '.join(r.data_lost)}" if r.data_lost else "")
                      + (f"\tLEFT: {', '.join(r.leftovers)}" if r.leftovers else ""))
        print(summary_text(results))
        if args.keep:
            print(f"case folders: {work / 'cases'}")
        bad = [r for r in results if r.cls in ("BUG", "ABORT") or r.data_lost]
        return 1 if bad else 0
    finally:
        if not args.keep and not args.work:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
