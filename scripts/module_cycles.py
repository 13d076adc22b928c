"""The import circles of one crate's module graph, with each strongly connected set of
two or more modules printed with its edges. Exit status 1 if there is one that the
file named by the second argument does not list as known (or if there is no graph at
all). Run by scripts/module-cycles.

    module_cycles.py <crate name> [known file] --source <crate dir>

reads the graph between the crate's files from its source (scripts/file_imports.py);
without `--source` it reads the DOT text of `cargo modules dependencies` (modules
only, "uses" edges) on standard input."""

import os
import re
import sys

import file_imports


def circles(edges):
    """The strongly connected sets of `edges` (Tarjan) that hold a circle."""
    index, low, stack, on, found = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            found.append(sorted(component))

    sys.setrecursionlimit(10000)
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return [c for c in found if len(c) > 1 or c[0] in edges[c[0]]]


def known_circles(path):
    """The circles listed in `path`: one a line, its modules separated by spaces;
    `#` starts a comment."""
    known = set()
    with open(path, encoding="utf-8") as f:
        for line in f:
            words = line.split("#", 1)[0].split()
            if words:
                known.add(frozenset(words))
    return known


def main():
    args = sys.argv[1:]
    source = None
    if "--source" in args:
        k = args.index("--source")
        source = args[k + 1]
        del args[k : k + 2]
    crate = args[0]
    known = known_circles(args[1]) if len(args) > 1 else set()
    edges = {}
    if source is not None:
        lib = crate.replace("-", "_")
        for a, bs in file_imports.edges(os.path.join(source, "src")).items():
            edges.setdefault(file_imports.name(lib, a), set()).update(
                file_imports.name(lib, b) for b in bs
            )
            for b in bs:
                edges.setdefault(file_imports.name(lib, b), set())
    else:
        for line in sys.stdin:
            m = re.match(r'\s*"([^"]+)" -> "([^"]+)" \[label="uses"', line)
            if m:
                edges.setdefault(m.group(1), set()).add(m.group(2))
                edges.setdefault(m.group(2), set())
    if not edges:
        print(f"{crate}: no module graph (is cargo-modules installed?)")
        return 1
    found = circles(edges)
    if not found:
        print(f"{crate}: {len(edges)} modules with imports, no import circles")
        return 0
    status = 0
    for c in found:
        if frozenset(c) in known:
            print(f"{crate}: known import circle among " + ", ".join(c))
        else:
            print(f"{crate}: import circle among " + ", ".join(c))
            status = 1
        for v in c:
            for w in sorted(edges[v] & set(c)):
                print(f"    {v} -> {w}")
    return status


if __name__ == "__main__":
    sys.exit(main())
