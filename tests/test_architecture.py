"""The dependency invariants ARCHITECTURE.md states hold in the workspace's cargo graph.

The list under "## Dependency invariants" is the single source: each bullet is one sentence,

- `X` does not depend on `Y`[, `Z` ... or `W`] [(why)].
- `X` does not depend on any other workspace crate [(why)].
- `X` does not depend on any workspace crate but `A`[, ... and `B`] [(why)].
- `X` built with `FLAGS` | its default features, then one of the above [(why)].

"Depend" is transitive over normal dependencies (dev- and build-dependencies do not count). A plain
sentence is checked on `cargo metadata --all-features` (the whole workspace, every feature on); a
"built with" one on `cargo tree -p X FLAGS` (that package's build alone).

The layer chart at the top of the file (`LAYER  CRATE  <- USES  ROLE`) is checked too: USES are the
crate's direct normal dependencies among the workspace's crates (optional ones after `;`, marked
"(feature)"), each of a layer above.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARCHITECTURE = ROOT / "ARCHITECTURE.md"
HEADING = "## Dependency invariants"

NAME = r"`[A-Za-z0-9_-]+`"
NAMES = rf"{NAME}(?:(?:, | or | and ){NAME})*"
SENTENCE = re.compile(
    rf"^(?P<subject>{NAME})"
    r"(?: built with (?:`(?P<flags>[^`]*)`|(?P<defaults>its default features)))?"
    r" does not depend on "
    rf"(?:(?P<other>any other workspace crate)|any workspace crate but (?P<allowed>{NAMES})|(?P<forbidden>{NAMES}))"
    r"(?: \(.*\))?\.$"
)


def invariant_lines(text: str) -> list[str]:
    """The bullets of the list under the invariants heading (up to the next heading)."""
    lines = text.splitlines()
    if HEADING not in lines:
        return []
    body = lines[lines.index(HEADING) + 1 :]
    end = next((i for i, line in enumerate(body) if line.startswith("#")), len(body))
    return [line[2:].strip() for line in body[:end] if line.startswith("- ")]


LINES = invariant_lines(ARCHITECTURE.read_text(encoding="utf-8"))


def names(text: str | None) -> list[str]:
    return re.findall(r"`([^`]+)`", text or "")


@dataclass
class Invariant:
    subject: str
    # None: the workspace-wide graph; otherwise the `cargo tree` arguments of a build of `subject`.
    flags: list[str] | None
    # Crates it must not reach; with `allowed`, every workspace crate not in it.
    forbidden: list[str]
    allowed: list[str] | None


def parse(line: str) -> Invariant:
    m = SENTENCE.match(line)
    if m is None:
        raise AssertionError(
            f"ARCHITECTURE.md, {HEADING}: {line!r} is not a dependency sentence; expected "
            "'`X` [built with `FLAGS`] does not depend on `Y`[, ... or `Z`] | any other workspace crate | "
            "any workspace crate but `A`[, ... and `B`] [(why)].'"
        )
    flags = None
    if m["flags"] is not None:
        flags = shlex.split(m["flags"])
    elif m["defaults"] is not None:
        flags = []
    allowed = None
    if m["other"] is not None:
        allowed = []
    elif m["allowed"] is not None:
        allowed = names(m["allowed"])
    return Invariant(names(m["subject"])[0], flags, names(m["forbidden"]), allowed)


def cargo(*args: str) -> str:
    done = subprocess.run(["cargo", *args], cwd=ROOT, capture_output=True, text=True, check=False)
    assert done.returncode == 0, f"cargo {' '.join(args)} failed ({done.returncode}):\n{done.stderr}"
    return done.stdout


@dataclass
class Graph:
    workspace: set[str]
    packages: set[str]
    # Package name -> names of its normal dependencies.
    edges: dict[str, set[str]]


@pytest.fixture(scope="module")
def graph() -> Graph:
    meta = json.loads(cargo("metadata", "--format-version", "1", "--all-features"))
    name = {p["id"]: p["name"] for p in meta["packages"]}
    edges: dict[str, set[str]] = {}
    for node in meta["resolve"]["nodes"]:
        normal = {name[d["pkg"]] for d in node["deps"] if any(k["kind"] is None for k in d["dep_kinds"])}
        edges.setdefault(name[node["id"]], set()).update(normal)
    return Graph({name[i] for i in meta["workspace_members"]}, set(name.values()), edges)


def build_edges(subject: str, flags: list[str]) -> dict[str, set[str]]:
    """The normal dependency edges of `cargo build -p subject flags`, from `cargo tree`."""
    out = cargo("tree", "-p", subject, *flags, "-e", "normal", "--prefix", "depth", "-f", "{p}")
    edges: dict[str, set[str]] = {}
    stack: list[str] = []
    for line in out.splitlines():
        m = re.match(r"^(\d+)(\S+)", line)
        if m is None:
            continue
        depth, package = int(m[1]), m[2]
        del stack[depth:]
        if stack:
            edges.setdefault(stack[-1], set()).add(package)
        stack.append(package)
    return edges


def path_to(edges: dict[str, set[str]], start: str, targets: set[str]) -> list[str] | None:
    """The shortest chain of edges from `start` to one of `targets`, or None."""
    parent: dict[str, str] = {}
    frontier, seen = [start], {start}
    while frontier:
        nxt = []
        for a in frontier:
            for b in sorted(edges.get(a, ())):
                if b in seen:
                    continue
                seen.add(b)
                parent[b] = a
                if b in targets:
                    chain = [b]
                    while chain[-1] != start:
                        chain.append(parent[chain[-1]])
                    return chain[::-1]
                nxt.append(b)
        frontier = nxt
    return None


CHART_ROW = re.compile(r"^ (?P<layer>\d| ) +(?P<crate>[a-z_]+) +<- (?P<uses>.+?)(?: {2,}.*)?$")


def chart(text: str) -> dict[str, tuple[int, set[str], set[str]]]:
    """Crate -> (layer, required, optional) of the first code block, whose rows use `<-`."""
    block = text.split("```")[1]
    rows: dict[str, tuple[int, set[str], set[str]]] = {}
    layer = -1
    for line in block.splitlines():
        m = CHART_ROW.match(line)
        if m is None:
            continue
        if m["layer"] != " ":
            layer = int(m["layer"])
        required, _, optional = m["uses"].partition(";")
        full = {n: n if n.startswith("boombox") else f"boombox_{n}" for n in re.findall(r"[a-z_]+", m["uses"])}
        rows[m["crate"]] = (
            layer,
            {full[n] for n in re.findall(r"[a-z_]+", required) if n != "none"},
            {full[n] for n in re.findall(r"[a-z_]+", optional.replace("(feature)", ""))},
        )
    return rows


def test_the_layer_chart_gives_each_crates_direct_dependencies() -> None:
    meta = json.loads(cargo("metadata", "--format-version", "1", "--no-deps"))
    workspace = {p["name"] for p in meta["packages"]}
    rows = chart(ARCHITECTURE.read_text(encoding="utf-8"))
    assert set(rows) == workspace, f"the layer chart lists {sorted(rows)}, the workspace has {sorted(workspace)}"
    for p in meta["packages"]:
        deps = [d for d in p["dependencies"] if d["kind"] is None and d["name"] in workspace]
        actual = ({d["name"] for d in deps if not d["optional"]}, {d["name"] for d in deps if d["optional"]})
        layer, *listed = rows[p["name"]]
        assert tuple(listed) == actual, (
            f"the layer chart gives {p['name']} <- {sorted(listed[0])}; optional {sorted(listed[1])}, "
            f"its Cargo.toml {sorted(actual[0])}; optional {sorted(actual[1])}"
        )
        for d in actual[0] | actual[1]:
            assert rows[d][0] < layer, (
                f"{p['name']} (layer {layer}) uses {d} (layer {rows[d][0]}), expected a layer above"
            )


def test_the_architecture_states_its_dependency_invariants() -> None:
    assert LINES, f"ARCHITECTURE.md has no list under {HEADING!r}"


@pytest.mark.parametrize("line", LINES)
def test_dependency_invariant(line: str, graph: Graph) -> None:
    inv = parse(line)
    assert inv.subject in graph.workspace, (
        f"{line!r} is about `{inv.subject}`, which is not a workspace crate; expected one of {sorted(graph.workspace)}"
    )
    for n in [*inv.forbidden, *(inv.allowed or [])]:
        assert n in graph.packages, (
            f"{line!r} names `{n}`, which is neither a workspace crate nor a dependency in Cargo.lock"
        )
    if inv.allowed is not None:
        targets = graph.workspace - {inv.subject, *inv.allowed}
    else:
        targets = set(inv.forbidden)
    if inv.flags is None:
        edges, how = graph.edges, "cargo metadata --all-features"
    else:
        edges, how = build_edges(inv.subject, inv.flags), shlex.join(["cargo", "tree", "-p", inv.subject, *inv.flags])
    chain = path_to(edges, inv.subject, targets)
    assert chain is None, (
        f"ARCHITECTURE.md says {line!r}, but {inv.subject} depends on {chain[-1]} through "
        f"{' -> '.join(chain)} ({how}, normal dependencies)"
    )


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("`a` does not depend on `b`.", Invariant("a", None, ["b"], None)),
        ("`a` does not depend on `b`, `c` or `d` (why).", Invariant("a", None, ["b", "c", "d"], None)),
        ("`a` does not depend on any other workspace crate.", Invariant("a", None, [], [])),
        ("`a` does not depend on any workspace crate but `b` and `c`.", Invariant("a", None, [], ["b", "c"])),
        (
            "`a` built with `--no-default-features --features live` does not depend on `b`.",
            Invariant("a", ["--no-default-features", "--features", "live"], ["b"], None),
        ),
        ("`a` built with its default features does not depend on `b`.", Invariant("a", [], ["b"], None)),
    ],
)
def test_sentences_parse(line: str, expected: Invariant) -> None:
    assert parse(line) == expected


@pytest.mark.parametrize("line", ["`a` depends on `b`.", "a does not depend on b.", "`a` does not depend on `b`"])
def test_other_sentences_are_refused(line: str) -> None:
    with pytest.raises(AssertionError, match="is not a dependency sentence"):
        parse(line)


def test_the_shortest_chain_is_found() -> None:
    edges = {"x": {"a", "b"}, "a": {"c"}, "b": set(), "c": {"y"}}
    assert path_to(edges, "x", {"y"}) == ["x", "a", "c", "y"]
    assert path_to(edges, "x", {"z"}) is None
