#!/usr/bin/env python3
"""Checks that every module includes only the modules below it (docs/architecture.md, "Modules
and layers"). The allowed dependencies are read from the ```layers block of that page, so the
picture and the check cannot drift apart.

  check_layers.py SOURCE_DIR

Each line of the table is `module: public deps (private deps)`. A module's public headers may
include `sar/<other>/...` only where <other> is reachable through public dependencies; its
library sources may also use its private dependencies and what their headers reach. Unit tests
(*_test.cc) may also use anything below the apps (the twin for ground truth, for example). A
module missing from the table, a dependency on an unknown module or a cycle is an error too.
Modules that run on a bench (BELIEVERS) may not read the twin's side of a rig outside their
tests (docs/rig.md, "Truth and belief"). Public headers must also keep the namespace rule of docs/development.md: the vocabulary modules
in `sar::`, every other module in `sar::<module>` (a bare `namespace sar {` may only
forward-declare). Exit 1 with one line per violation: file:line: what is wrong.
"""
import os
import re
import sys

INCLUDE = re.compile(r'^\s*#\s*include\s+"sar/([a-z_0-9]+)/')
NAMESPACE = re.compile(r'^namespace (sar(?:::[a-z_0-9]+)?) \{')
# docs/rig.md, "Truth and belief": the runtime knows the devices only through calibration. The
# modules that run on a bench may not read the twin's side of a rig (its scene, its design, its
# tolerances, its truth); only `sim`, `devices` (which builds the twin), the apps and tests do.
BELIEVERS = {'touch', 'registration', 'tracking', 'calib', 'lesson', 'recon', 'session'}
TWIN = re.compile(r'(\.|->)scene\b|\bTwinTruth\b|\bAsDrawn\b|\bTwinDesign\b|\bMounting\b|\bSimScene\b')
# docs/development.md, "Names": the vocabulary modules are sar::, every other is sar::<module>.
VOCABULARY = {'core', 'camera', 'assets', 'sensing', 'scene', 'shaders'}


def ForwardDeclarationsOnly(path, line):
    """Whether the namespace opened at `line` (1-based) holds only `class X;` / `struct X;`
    declarations (templates included)."""
    for text in open(path, encoding='utf-8').read().split('\n')[line:]:
        t = text.strip()
        if not t or t.startswith('//'):
            continue
        if t.startswith('}'):
            return True
        if t.startswith('template <') and t.endswith('>'):
            continue  # the template head of the declaration on the next line
        if not (t.startswith(('class ', 'struct ')) and t.endswith(';')):
            return False
    return False


def read_table(doc):
    text = open(doc, encoding='utf-8').read()
    m = re.search(r'```layers\n(.*?)```', text, re.S)
    if not m:
        sys.exit(f'{doc}: no ```layers block')
    deps = {}
    for n, line in enumerate(m.group(1).splitlines(), 1):
        line = line.split('#')[0].strip()
        if not line:
            continue
        name, _, rest = line.partition(':')
        private = ' '.join(re.findall(r'\(([^)]*)\)', rest)).split()
        public = re.sub(r'\([^)]*\)', ' ', rest).split()
        deps[name.strip()] = (public, private)
    return deps


def closure(deps, errors):
    """(header_reach, source_reach) per module."""
    headers = {}

    def visit(m, stack):
        if m in headers:
            return headers[m]
        if m in stack:
            errors.append(f'docs/architecture.md: the layers have a cycle: {" -> ".join(stack + [m])}')
            return set()
        public, private = deps.get(m, ([], []))
        out = set()
        for d in public + private:
            if d not in deps:
                errors.append(f'docs/architecture.md: {m} depends on {d}, which is not in the table')
                continue
            reached = {d} | visit(d, stack + [m])
            if d in public:
                out |= reached
        headers[m] = out
        return out

    sources = {}
    for m in deps:
        visit(m, [])
    for m, (public, private) in deps.items():
        sources[m] = set(headers[m])
        for d in private:
            sources[m] |= {d} | headers.get(d, set())
    return headers, sources


def modules(root):
    found = {}
    engine = os.path.join(root, 'engine')
    for m in sorted(os.listdir(engine)):
        if os.path.isdir(os.path.join(engine, m, 'include')) or os.path.isdir(os.path.join(engine, m, 'src')):
            found[m] = os.path.join(engine, m)
    found['calib'] = os.path.join(root, 'calib')
    return found


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else '.'
    errors = []
    deps = read_table(os.path.join(root, 'docs', 'architecture.md'))
    header_reach, source_reach = closure(deps, errors)
    below_apps = set(deps)
    for m, path in modules(root).items():
        if m not in deps:
            errors.append(f'{os.path.relpath(path, root)}: module {m} is not in docs/architecture.md\'s layers')
            continue
        for dirpath, _, files in os.walk(path):
            for f in sorted(files):
                if not f.endswith(('.h', '.cc')):
                    continue
                full = os.path.join(dirpath, f)
                is_header = os.sep + 'include' + os.sep in full
                if f.endswith('_test.cc'):
                    allowed = below_apps
                else:
                    allowed = (header_reach[m] if is_header else source_reach[m]) | {m}
                want = 'sar' if m in VOCABULARY else 'sar::' + m
                for n, line in enumerate(open(full, encoding='utf-8'), 1):
                    ns = NAMESPACE.match(line)
                    # Another namespace is fine where it only forward-declares (`class Platform;`).
                    if is_header and ns and ns.group(1) != want and not ForwardDeclarationsOnly(full, n):
                        errors.append(f'{os.path.relpath(full, root)}:{n}: {m}\'s headers declare {ns.group(1)}; '
                                      f'the rule (docs/development.md) says {want}')
                    code = line.split('//')[0]
                    if m in BELIEVERS and not f.endswith('_test.cc') and TWIN.search(code):
                        errors.append(f'{os.path.relpath(full, root)}:{n}: {m} reads the twin '
                                      f'({TWIN.search(code).group(0).strip(".->")}); the runtime knows the rig only '
                                      f'through its calibration (docs/rig.md, "Truth and belief")')
                    inc = INCLUDE.match(line)
                    if inc and inc.group(1) not in allowed:
                        what = 'a test' if f.endswith('_test.cc') else ('a header' if is_header else 'a source')
                        errors.append(f'{os.path.relpath(full, root)}:{n}: {what} of {m} includes sar/{inc.group(1)}/, '
                                      f'which docs/architecture.md\'s layers do not put below it'
                                      + (' (for its headers)' if is_header else ''))
    for e in errors:
        print(e)
    print(f'check_layers: {len(deps)} modules, {len(errors)} violation(s)')
    return 1 if errors else 0


if __name__ == '__main__':
    sys.exit(main())
