"""No import cycle between the top-level modules of any workspace crate (docs/architecture.md):
a module is a file `src/<name>.rs` or folder `src/<name>/`; module A depends on B when code
outside A's tests names `crate::B…`, or a top-level file of A names `super::B…` (including
`crate::{B, …}` groups). Cargo already refuses cycles between crates.

`cargo modules dependencies --acyclic` (0.27, the newest release for this toolchain) reports
every type and its own methods as a cycle even with `--no-fns`, and takes 25 min to build on
the CI machine, so the check is this scan."""

import re
from collections import defaultdict
from pathlib import Path

from conftest import ROOT

CRATES = sorted([p.parent for p in (ROOT / "crates").glob("*/Cargo.toml")] +
                [p.parent for p in (ROOT / "fmus").glob("*/Cargo.toml")] + [ROOT])


def top_modules(src):
    return {p.stem for p in src.glob("*.rs") if p.stem not in ("lib", "main")} | \
           {p.name for p in src.iterdir() if p.is_dir() and p.name != "bin"}


def named(text, prefix, mods):
    """Top-level modules named after `prefix::` in `text` (single paths and `{…}` groups)."""
    out = set()
    for m in re.finditer(rf"\b{prefix}::(\{{[^;]*?\}}|\w+)", text, re.S):
        g = m.group(1)
        heads = re.findall(r"(?:^|[{,])\s*(\w+)", g) if g.startswith("{") else [g]
        out |= {h for h in heads if h in mods}
    return out


def graph(crate):
    src = crate / "src"
    mods = top_modules(src)
    g = defaultdict(set)
    for f in src.rglob("*.rs"):
        rel = f.relative_to(src).parts
        if rel[0] == "bin" or f.stem in ("lib", "main") and len(rel) == 1:
            continue
        owner = rel[0][:-3] if rel[0].endswith(".rs") else rel[0]
        if f.name == "tests.rs":
            continue
        text = f.read_text().split("#[cfg(test)]")[0]
        text = re.sub(r"//[^\n]*", "", text)
        deps = named(text, "crate", mods)
        if len(rel) == 1:
            deps |= named(text, "super", mods)
        g[owner] |= deps - {owner}
    return mods, g


def cycles(mods, g):
    index, low, stack, on, out, n = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = n[0]
        n[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(mods):
        if v not in index:
            visit(v)
    return out


def test_the_scan_finds_a_cycle(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "lib.rs").write_text("mod a;\nmod b;\nmod c;\n")
    (src / "a.rs").write_text("use crate::b::X;\n")
    (src / "b.rs").write_text("use super::{c::Y, other};\n")
    (src / "c.rs").write_text("pub fn f() { crate::a::g() }\n#[cfg(test)]\nmod tests { use crate::b; }\n")
    mods, g = graph(tmp_path)
    assert cycles(mods, g) == [["a", "b", "c"]]
    (src / "c.rs").write_text("pub fn f() {}\n#[cfg(test)]\nmod tests { use crate::a; }\n")
    mods, g = graph(tmp_path)
    assert cycles(mods, g) == []


def test_no_crate_has_a_module_cycle():
    found = {}
    for crate in CRATES:
        mods, g = graph(crate)
        c = cycles(mods, g)
        if c:
            found[str(crate.relative_to(ROOT))] = c
    assert found == {}, found
