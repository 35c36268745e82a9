#!/usr/bin/env python3
"""Checks the shape of the source tree: layers, import cycles, function sizes.

Usage: python3 tools/architecture_check.py [--verbose]

* Layers: every `crate::…`, `super::…` and `mefsim::…` path in src/ outside `#[cfg(test)]`
  modules (tests may use any layer) is resolved to the module (file) it names; a module may use only modules of its own layer or of earlier layers, in the
  order mesh, fem, physics, solvers, coupling, analysis, io, sim, studies, cli.
* Cycles: the module graph (a parent's re-exports of its children and a child's use of its
  parent's re-exports are not edges: they are the same module's facade) must be acyclic;
  strongly connected components of more than one module are reported.
* Sizes: no function in src/sim, src/coupling or src/cli longer than 150 lines; the time loop
  (`run_to_step` in src/sim/driver.rs) is reported, and must stay within about 80 lines.

Prints the largest functions of sim/, coupling/ and cli/ and exits non-zero on any violation.
"""

import os
import re
import sys

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")
LAYERS = ["mesh", "fem", "physics", "solvers", "coupling", "analysis", "io", "sim", "studies", "cli"]
SIZE_CHECKED = ("sim", "coupling", "cli")
MAX_FUNCTION = 150
MAX_TIME_LOOP = 80


def module_of(path):
    """Module path (tuple) of a source file: src/a/b.rs -> ('a', 'b'); src/a/mod.rs -> ('a',)."""
    rel = os.path.relpath(path, ROOT).replace(os.sep, "/")
    if rel in ("lib.rs", "main.rs"):
        return ("cli",) if rel == "main.rs" else ()
    parts = rel[:-3].split("/")
    if parts[-1] == "mod":
        parts = parts[:-1]
    return tuple(parts)


def strip_comments_and_strings(text):
    """The code with comments, string and char literals blanked (line structure kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "r" and re.match(r'r#*"', text[i:]) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == "_")):
            m = re.match(r'r(#*)"', text[i:])
            close = '"' + m.group(1)
            j = text.find(close, i + len(m.group(0)))
            j = n if j < 0 else j + len(close)
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append(re.sub(r"[^\n]", " ", text[i:j + 1]))
            i = j + 1
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", text[i:i + 4]):
            m = re.match(r"'(\\.|[^\\'])'", text[i:i + 4])
            out.append(" " * len(m.group(0)))
            i += len(m.group(0))
        else:
            out.append(c)
            i += 1
    return "".join(out)


def strip_test_modules(code):
    """The code without `#[cfg(test)] mod … { … }` blocks: tests may use any layer."""
    out = code
    for m in reversed(list(re.finditer(r"#\[cfg\(test\)\]\s*mod\s+[A-Za-z_][A-Za-z0-9_]*\s*\{", code))):
        depth, j = 0, m.end() - 1
        while j < len(code):
            if code[j] == "{":
                depth += 1
            elif code[j] == "}":
                depth -= 1
                if depth == 0:
                    break
            j += 1
        out = out[:m.start()] + re.sub(r"[^\n]", " ", out[m.start():j + 1]) + out[j + 1:]
    return out


PATH = re.compile(r"\b(crate|super|mefsim|self)((?:::[A-Za-z_][A-Za-z0-9_]*)+)(::\{([^}]*)\})?")


def references(module, code, modules):
    """The modules a file's code names."""
    found = set()
    for m in PATH.finditer(code):
        head, tail, _, braces = m.group(1), m.group(2), m.group(3), m.group(4)
        parts = tail.strip(":").split("::")
        if head in ("crate", "mefsim"):
            base = []
        elif head == "self":
            base = list(module)
        else:
            base = list(module)
            # `super` of a file module is its parent; chained `super::super` is rare here.
            base = base[:-1]
            while parts and parts[0] == "super":
                base = base[:-1]
                parts = parts[1:]
        candidates = [base + parts]
        if braces:
            for item in braces.split(","):
                first = item.strip().split("::")[0].strip()
                if first and first != "self":
                    candidates.append(base + parts + [first])
        for c in candidates:
            for k in range(len(c), 0, -1):
                t = tuple(c[:k])
                if t in modules:
                    found.add(t)
                    break
    found.discard(module)
    return found


def is_facade_edge(a, b):
    """A parent's re-export of a descendant, or a descendant's use of its parent."""
    return b[:len(a)] == a or a[:len(b)] == b


def sccs(graph):
    """Tarjan's strongly connected components."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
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
            out.append(comp)

    sys.setrecursionlimit(10000)
    for v in graph:
        if v not in index:
            visit(v)
    return out


FN = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:const\s+)?(?:unsafe\s+)?fn\s+([A-Za-z_][A-Za-z0-9_]*)")


def functions(code):
    """(name, first line, line count) of every function with a body."""
    lines = code.split("\n")
    out = []
    for i, line in enumerate(lines):
        m = FN.match(line)
        if not m:
            continue
        depth, started = 0, False
        for j in range(i, len(lines)):
            for ch in lines[j]:
                if ch == "{":
                    depth += 1
                    started = True
                elif ch == "}":
                    depth -= 1
                elif ch == ";" and not started and depth == 0:
                    depth = -1
                    break
            if depth == -1:
                break
            if started and depth == 0:
                out.append((m.group(1), i + 1, j - i + 1))
                break
    return out


def main():
    verbose = "--verbose" in sys.argv
    files = {}
    for d, _, names in os.walk(ROOT):
        for name in names:
            if name.endswith(".rs"):
                p = os.path.join(d, name)
                files[p] = module_of(p)
    modules = set(files.values())
    graph = {m: set() for m in modules}
    problems = []
    for path, module in files.items():
        code = strip_test_modules(strip_comments_and_strings(open(path, encoding="utf-8").read()))
        for dep in references(module, code, modules):
            if not module or not dep:
                continue
            la, lb = LAYERS.index(module[0]), LAYERS.index(dep[0])
            if lb > la:
                problems.append(f"layer: {'::'.join(module)} uses {'::'.join(dep)} (a later layer)")
            if not is_facade_edge(module, dep):
                graph[module].add(dep)
    for comp in sccs(graph):
        if len(comp) > 1:
            problems.append("cycle: " + " <-> ".join(sorted("::".join(c) for c in comp)))
    largest = {}
    loop_lines = None
    for path, module in sorted(files.items()):
        code = strip_comments_and_strings(open(path, encoding="utf-8").read())
        layer = module[0] if module else ""
        for name, line, count in functions(code):
            rel = os.path.relpath(path, os.path.join(ROOT, "..")).replace(os.sep, "/")
            if layer in SIZE_CHECKED:
                if count > largest.get(layer, ("", 0, 0))[2]:
                    largest[layer] = (f"{rel}:{line} {name}", line, count)
                if count > MAX_FUNCTION:
                    problems.append(f"size: {rel}:{line} {name} has {count} lines (> {MAX_FUNCTION})")
            if rel == "src/sim/driver.rs" and name == "run_to_step":
                loop_lines = count
    edges = sum(len(v) for v in graph.values())
    print(f"{len(modules)} modules, {edges} import edges between them, layers {' -> '.join(LAYERS)}")
    for layer in SIZE_CHECKED:
        where, _, count = largest.get(layer, ("-", 0, 0))
        print(f"largest function in {layer}/: {count} lines ({where})")
    print(f"time loop (sim::driver run_to_step): {loop_lines} lines")
    if loop_lines is None or loop_lines > MAX_TIME_LOOP:
        problems.append(f"the time loop has {loop_lines} lines (about {MAX_TIME_LOOP} at most)")
    if verbose:
        for m in sorted(graph):
            print("::".join(m), "->", ", ".join(sorted("::".join(d) for d in graph[m])))
    for p in problems:
        print("FAIL", p)
    print("ok: no import cycle, no layer inversion, functions within bounds" if not problems else f"{len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
