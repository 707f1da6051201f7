#!/usr/bin/env python3
"""The workspace's import structure, checked (issue: architecture).

1. Inside each crate no module imports, directly or through others, a module that imports it
   back (`crate::a` in b and `crate::b` in a, or a longer circle). Tests and comments are not
   counted: a test may reach anywhere.
2. The table of crates and their imports in docs/architecture.md is the one the Cargo.toml files
   declare, so the map a newcomer reads is the real one.

Exit status 1 with every problem listed, 0 when both hold.
"""
import os
import re
import sys
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def modules(src):
    """Module name -> file, for the files and `name/mod.rs` folders at the top of `src`."""
    found = {}
    for entry in os.listdir(src):
        path = os.path.join(src, entry)
        if entry.endswith(".rs") and entry not in ("lib.rs", "main.rs"):
            found[entry[:-3]] = path
        elif os.path.isfile(os.path.join(path, "mod.rs")):
            found[entry] = os.path.join(path, "mod.rs")
    return found


def code_of(path):
    """The file's code without its tests and comments."""
    text = open(path, encoding="utf-8").read().split("#[cfg(test)]")[0]
    return "\n".join(line for line in text.splitlines() if not line.strip().startswith("//"))


def circles(graph):
    """Every circle of the graph, each once (starting at its smallest module)."""
    out = []

    def walk(start, node, path):
        for nxt in sorted(graph[node]):
            if nxt == start:
                out.append(path + [start])
            elif nxt not in path and nxt > start:
                walk(start, nxt, path + [nxt])

    for start in sorted(graph):
        walk(start, start, [start])
    return out


def main():
    problems = []
    crates_dir = os.path.join(ROOT, "crates")
    declared = {}
    for crate in sorted(os.listdir(crates_dir)):
        manifest = os.path.join(crates_dir, crate, "Cargo.toml")
        if not os.path.isfile(manifest):
            continue
        with open(manifest, "rb") as f:
            cargo = tomllib.load(f)
        deps = cargo.get("dependencies", {})
        declared[cargo["package"]["name"]] = sorted(d for d in deps if d.startswith("readerlab"))
        src = os.path.join(crates_dir, crate, "src")
        mods = modules(src)
        graph = {m: set() for m in mods}
        for m, path in mods.items():
            for used in re.findall(r"crate::([a-z_]+)", code_of(path)):
                if used in mods and used != m:
                    graph[m].add(used)
        for circle in circles(graph):
            problems.append(f"{crate}: modules import each other: {' -> '.join(circle)}")
    doc = open(os.path.join(ROOT, "docs/architecture.md"), encoding="utf-8").read()
    table = {}
    for row in re.findall(r"^\| `(readerlab[a-z-]*)`[^|]*\| (.*) \|$", doc, re.M):
        crate, imports = row
        table[crate] = sorted(re.findall(r"`(readerlab[a-z-]*)`", imports))
    for crate, deps in declared.items():
        if crate not in table:
            problems.append(f"docs/architecture.md: the crate table has no row for `{crate}`")
        elif table[crate] != deps:
            problems.append(f"docs/architecture.md: `{crate}` imports {deps} (Cargo.toml), the table says {table[crate]}")
    for crate in table:
        if crate not in declared:
            problems.append(f"docs/architecture.md: the crate table names `{crate}`, which the workspace does not have")
    for p in problems:
        print(f"check_imports: {p}", file=sys.stderr)
    if not problems:
        print(f"check_imports: {len(declared)} crates, no import circles, docs/architecture.md's table is the workspace's")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
