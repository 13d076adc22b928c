"""Tests of scripts/file_imports.py and scripts/module_cycles.py on small crates written
to a temporary directory: a circle through a `use` and a path in a function body is
found; re-exports, comments, strings and `#[cfg(test)]` items make no edge; a path
through a facade is an edge to the defining file. Run by CI:

    python3 scripts/test_module_cycles.py
"""

import os
import subprocess
import sys
import tempfile
import unittest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import file_imports  # noqa: E402


def crate(files):
    """A crate directory holding `files` (path under `src/` -> text)."""
    d = tempfile.mkdtemp()
    for path, text in files.items():
        p = os.path.join(d, "src", path)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        with open(p, "w", encoding="utf-8") as f:
            f.write(text)
    return d


def graph(files):
    """The edges of a crate of `files`, as `a -> b` strings."""
    g = file_imports.edges(os.path.join(crate(files), "src"))
    return sorted(
        f"{'::'.join(a) or 'crate'} -> {'::'.join(b) or 'crate'}" for a, bs in g.items() for b in bs
    )


def cycles(files, known=""):
    """The exit status and output of module_cycles.py on a crate of `files`."""
    d = crate(files)
    k = os.path.join(d, "known")
    with open(k, "w", encoding="utf-8") as f:
        f.write(known)
    p = subprocess.run(
        [sys.executable, os.path.join(HERE, "module_cycles.py"), "demo", k, "--source", d],
        capture_output=True,
        text=True,
        check=False,
    )
    return p.returncode, p.stdout


class FileImports(unittest.TestCase):
    def test_body_path_and_use_make_a_circle(self):
        files = {
            "lib.rs": "mod a;\nmod b;\n",
            "a.rs": "use crate::b::Thing;\npub fn f() {}\n",
            "b.rs": "pub struct Thing;\nfn g() { crate::a::f(); }\n",
        }
        self.assertEqual(graph(files), ["a -> b", "b -> a"])
        status, out = cycles(files)
        self.assertEqual(status, 1)
        self.assertIn("import circle among demo::a, demo::b", out)

    def test_known_circle_is_reported_without_failing(self):
        files = {
            "lib.rs": "mod a;\nmod b;\n",
            "a.rs": "use crate::b::Thing;\npub fn f() {}\n",
            "b.rs": "pub struct Thing;\nuse super::a::f;\n",
        }
        status, out = cycles(files, known="# a comment\ndemo::a demo::b\n")
        self.assertEqual(status, 0, out)
        self.assertIn("known import circle", out)

    def test_reexports_comments_strings_and_tests_make_no_edge(self):
        files = {
            "lib.rs": "mod a;\nmod b;\npub use b::Thing;\n",
            "a.rs": (
                "// use crate::b::Thing;\n"
                "/* crate::b::Thing /* nested */ crate::b::Thing */\n"
                'const S: &str = "crate::b::Thing";\n'
                "const R: &str = r#\"use crate::b::Thing;\"#;\n"
                "const C: char = '\"';\n"
                "/// [`crate::b::Thing`]\n"
                "pub fn f<'a>(x: &'a str) -> &'a str { x }\n"
                "#[cfg(test)]\nmod tests { use crate::b::Thing; }\n"
                "#[cfg(test)]\nuse crate::b::Thing;\n"
            ),
            "b.rs": "pub struct Thing;\nuse crate::a::f;\npub use crate::a::f as g;\n",
        }
        self.assertEqual(graph(files), ["b -> a"])
        self.assertEqual(cycles(files)[0], 0)

    def test_facade_paths_resolve_to_the_defining_file(self):
        files = {
            "lib.rs": "pub mod outer;\npub use outer::{Item, inner};\n",
            "outer/mod.rs": "mod inner_impl;\npub mod inner;\npub use inner_impl::Item;\n",
            "outer/inner_impl.rs": "pub struct Item;\n",
            "outer/inner.rs": "use super::Item;\npub fn h() {}\n",
            "user.rs": "",
        }
        files["lib.rs"] += "mod user;\n"
        files["user.rs"] = "use crate::{Item, inner::h};\n"
        self.assertEqual(
            graph(files),
            [
                "outer::inner -> outer::inner_impl",
                "user -> outer::inner",
                "user -> outer::inner_impl",
            ],
        )

    def test_nested_use_groups_and_self(self):
        files = {
            "lib.rs": "mod a;\nmod b;\nmod c;\n",
            "a.rs": "use crate::{b::{self, X}, c::Y as Z};\n",
            "b.rs": "pub struct X;\n",
            "c.rs": "pub struct Y;\n",
        }
        self.assertEqual(graph(files), ["a -> b", "a -> c"])


if __name__ == "__main__":
    unittest.main()
