"""The import graph between the files of one crate's library, read from its source.

A node is a file module (`src/lib.rs` is the crate root, `src/a/b.rs` or `src/a/b/mod.rs`
is `crate::a::b`); a module written inline (`mod facade { ... }`) belongs to its file. An
edge A -> B means that file A names an item of file B: in a `use` declaration or as a
`crate::`/`super::`/`self::` path anywhere in its code. A re-export (`pub use`,
`pub(crate) use`) is the module's facade, not a use by its code, and is no edge; a
name it brings in and the file's own code then uses bare is not seen. Comments, doc
comments, strings and `#[cfg(test)]` items are not read. A path is followed through the
re-exports it passes (`crate::Control` through `pub use driving::Control` and
`pub use model::Control` to `crate::driving::model`), so naming an item through a
facade is an edge to the file that defines it, not to the facade.

This differs from `cargo modules dependencies` in one way on purpose: that tool
counts a type's inherent impls in the type's module wherever they are written, so the
car's `impl Mpc<Model, Driving<..>, ..> { fn step(..) }` in `driving/mod.rs` shows as
`mpc` using `driving`. Here an impl belongs to the file it is written in.

    python3 scripts/file_imports.py <crate dir>

prints the graph as `a -> b` lines; `scripts/module_cycles.py --source <crate dir>`
finds its circles."""

import os
import re
import sys

TOKEN = re.compile(
    r"""
    (?P<space>\s+)
  | (?P<line_comment>//[^\n]*)
  | (?P<block_comment>/\*)
  | (?P<raw_string>b?r(?P<hashes>\#*)")
  | (?P<string>b?"(?:[^"\\]|\\.)*")
  | (?P<char>b?'(?:[^'\\\n]|\\[^\n]+?)')
  | (?P<lifetime>'[A-Za-z_][A-Za-z0-9_]*)
  | (?P<ident>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<path_sep>::)
  | (?P<punct>.)
    """,
    re.VERBOSE | re.DOTALL,
)


def read(path):
    """The text of the file at `path`."""
    with open(path, encoding="utf-8") as f:
        return f.read()


def tokens(text):
    """The code tokens of `text`: identifiers, `::` and single punctuation characters,
    without comments, strings, characters and lifetimes."""
    out = []
    i = 0
    n = len(text)
    while i < n:
        m = TOKEN.match(text, i)
        kind = m.lastgroup if m.lastgroup != "hashes" else "raw_string"
        if m.group("block_comment"):
            depth, j = 1, m.end()
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            i = j
            continue
        if m.group("raw_string") is not None:
            close = '"' + m.group("hashes")
            j = text.find(close, m.end())
            i = n if j < 0 else j + len(close)
            continue
        i = m.end()
        if kind in ("ident", "path_sep", "punct"):
            out.append(m.group(0))
    return out


def without_test_items(toks):
    """`toks` without the items under `#[cfg(test)]` (a test module, a test-only
    import or function): from the attribute to the item's closing `;` or `}`."""
    out = []
    i = 0
    while i < len(toks):
        if toks[i : i + 7] == ["#", "[", "cfg", "(", "test", ")", "]"]:
            j = i + 7
            while j < len(toks) and toks[j] not in (";", "{"):
                j += 1
            if j < len(toks) and toks[j] == "{":
                depth = 0
                while j < len(toks):
                    depth += {"{": 1, "}": -1}.get(toks[j], 0)
                    j += 1
                    if depth == 0:
                        break
            else:
                j += 1
            i = j
            continue
        out.append(toks[i])
        i += 1
    return out


def use_trees(toks, start):
    """The paths of the `use` tree starting at `toks[start]`, each a list of segments
    (a glob ends in `*`, `self` in a group means the group's prefix), and the index
    after its `;`."""
    paths = []

    def tree(i, prefix):
        path = list(prefix)
        while i < len(toks):
            t = toks[i]
            if t == "{":
                i += 1
                while toks[i] != "}":
                    i = tree(i, path)
                    if toks[i] == ",":
                        i += 1
                return i + 1
            if t == "::":
                i += 1
                continue
            if t == "as":
                i += 2
                continue
            if t in (",", ";", "}"):
                if path:
                    paths.append([prefix[-1]] if path == prefix + ["self"] and prefix else path)
                return i
            path.append(t)
            i += 1
        return i

    i = tree(start, [])
    while i < len(toks) and toks[i] != ";":
        i += 1
    return paths, i + 1


class Module:
    """One module: its path, its file, its child modules and its re-exports."""

    def __init__(self, path, file):
        self.path = path
        self.file = file
        self.children = {}
        self.reexports = {}
        self.globs = []
        self.defined = set()


def child_file(parent_file, parent_is_dir_owner, name):
    """The file of child module `name` of a module in `parent_file`."""
    base = os.path.dirname(parent_file)
    if not parent_is_dir_owner:
        base = os.path.join(base, os.path.splitext(os.path.basename(parent_file))[0])
    for candidate in (os.path.join(base, name + ".rs"), os.path.join(base, name, "mod.rs")):
        if os.path.exists(candidate):
            return candidate
    return None


def read_crate(src):
    """Every module of the library rooted at `src/lib.rs`, with the tokens of each file,
    keyed by module path (a tuple; the root is `()`)."""
    modules = {}
    file_tokens = {}

    def load(path, file, toks, dir_owner):
        m = Module(path, file)
        modules[path] = m
        i = 0
        depth = 0
        while i < len(toks):
            t = toks[i]
            if t == "{":
                depth += 1
            elif t == "}":
                depth -= 1
            elif depth == 0 and t == "mod" and i + 2 < len(toks):
                name = toks[i + 1]
                if toks[i + 2] == ";":
                    f = child_file(file, dir_owner, name)
                    if f:
                        ct = without_test_items(tokens(read(f)))
                        file_tokens[path + (name,)] = (f, ct)
                        m.children[name] = load(
                            path + (name,), f, ct, os.path.basename(f) == "mod.rs"
                        )
                elif toks[i + 2] == "{":
                    j, d = i + 2, 0
                    while j < len(toks):
                        d += {"{": 1, "}": -1}.get(toks[j], 0)
                        j += 1
                        if d == 0:
                            break
                    m.children[name] = load(path + (name,), file, toks[i + 3 : j - 1], dir_owner)
                    i = j
                    continue
            elif depth == 0 and t == "use":
                public = i > 0 and toks[i - 1] in ("pub", ")")
                paths, j = use_trees(toks, i + 1)
                if public:
                    for p in paths:
                        if p[-1] == "*":
                            m.globs.append(p[:-1])
                        else:
                            m.reexports[p[-1]] = p
                i = j
                continue
            elif depth == 0 and t in ("fn", "struct", "enum", "trait", "type", "const", "static", "union") and i + 1 < len(toks):
                m.defined.add(toks[i + 1])
            elif depth == 0 and t == "macro_rules" and i + 2 < len(toks):
                m.defined.add(toks[i + 2])
            i += 1
        return m

    root = os.path.join(src, "lib.rs")
    rt = without_test_items(tokens(read(root)))
    file_tokens[()] = (root, rt)
    load((), root, rt, True)
    return modules, file_tokens


def absolute(modules, here, segments):
    """`segments` as a path from the crate root, seen from module `here`, or None for a
    path into another crate."""
    segs = list(segments)
    if not segs:
        return None
    if segs[0] == "crate":
        return segs[1:]
    base = list(here)
    if segs[0] in ("self", "super"):
        while segs and segs[0] in ("self", "super"):
            if segs[0] == "super":
                if not base:
                    return None
                base.pop()
            segs.pop(0)
        return base + segs
    if segs[0] in modules[tuple(here)].children:
        return base + segs
    return None


def resolve(modules, path, seen=None):
    """The module that defines the item at `path` (segments from the root): walks down
    child modules and follows re-exports."""
    seen = set() if seen is None else seen
    key = tuple(path)
    if key in seen:
        return None
    seen.add(key)
    module = modules[()]
    for k, seg in enumerate(path):
        if seg in module.children:
            module = module.children[seg]
            continue
        if seg in module.defined:
            return module.path
        if seg in module.reexports:
            target = absolute(modules, module.path, module.reexports[seg])
            if target is None:
                return None
            return resolve(modules, target + list(path[k + 1 :]), seen)
        for g in module.globs:
            target = absolute(modules, module.path, g)
            if target is not None:
                found = resolve(modules, target + list(path[k:]), seen)
                if found is not None:
                    return found
        return module.path
    return module.path


def file_of(modules, path):
    """The file module holding module `path` (an inline module is its file's)."""
    path = tuple(path)
    while path and modules[path].file == modules[path[:-1]].file:
        path = path[:-1]
    return path


def edges(src):
    """The graph: file module path -> the file module paths it names."""
    modules, file_tokens = read_crate(src)
    graph = {p: set() for p in file_tokens}
    for path, (_, toks) in file_tokens.items():
        # Module by module of this file: inline modules resolve relative to themselves.
        spans = [(path, toks)]
        for here, toks in spans:
            i = 0
            while i < len(toks):
                named = []
                if toks[i] == "use":
                    public = i > 0 and toks[i - 1] in ("pub", ")")
                    named, i = use_trees(toks, i + 1)
                    if public:
                        # A re-export is the module's facade, not a use by its code.
                        continue
                    named = [p[:-1] if p[-1] == "*" else p for p in named]
                elif toks[i] in ("crate", "super", "self") and i + 1 < len(toks) and toks[i + 1] == "::" and (
                    i == 0 or toks[i - 1] != "::"
                ):
                    j = i
                    seg = []
                    while j < len(toks) and (toks[j] == "::" or (j == i or toks[j - 1] == "::")):
                        if toks[j] != "::":
                            seg.append(toks[j])
                        j += 1
                    named = [seg]
                    i = j
                else:
                    i += 1
                    continue
                for p in named:
                    target = absolute(modules, here, p)
                    if target is None:
                        continue
                    found = resolve(modules, target)
                    if found is None:
                        continue
                    to = file_of(modules, found)
                    if to != path:
                        graph[path].add(to)
    return graph


def name(crate, path):
    """A module path as `crate::a::b`."""
    return "::".join([crate] + list(path))


def main():
    crate_dir = sys.argv[1]
    crate = os.path.basename(os.path.abspath(crate_dir)).replace("-", "_")
    for a, bs in sorted(edges(os.path.join(crate_dir, "src")).items()):
        for b in sorted(bs):
            print(f"{name(crate, a)} -> {name(crate, b)}")


if __name__ == "__main__":
    main()
