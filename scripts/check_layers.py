#!/usr/bin/env python3
"""Checks the crate layering of the a4t workspace (after rerun's check_*_dependencies.py).

Each crate may depend only on crates of a strictly lower layer, and libtorch (tch,
torch-sys) may reach only a4t_nets and the CLI: a user who only wants depth completion
or the generator must never need a PyTorch install (DESIGN.md, "Build seams").
Also checks that ARCHITECTURE.md's crate table is the crates' Cargo descriptions (rerun's
crate table is its Cargo metadata); `--table` prints that table, to paste after a change.
Uses only `cargo metadata` (no build). Exits 1 with a message naming the offending edge or row.
"""
import json
import pathlib
import subprocess
import sys

TABLE_HEADER = "| crate | what it is for (= its Cargo description) |"
ARCHITECTURE = pathlib.Path(__file__).resolve().parent.parent / "ARCHITECTURE.md"

LAYERS = {
    "a4t_core": 0,
    "a4t_io": 1,
    "a4t_geom": 1,
    "a4t_eval": 1,
    "a4t_viz": 1,
    "a4t_synth": 2,
    "a4t_nets": 2,
    "a4t_depth": 2,
    "a4t_manip": 3,
    "a4t_pipeline": 4,
    "a4t_cli": 9,
    # The lean drop-in executable: must never reach libtorch (not in TORCH_ALLOWED).
    "a4t_depth2depth": 9,
}
TORCH = {"tch", "torch-sys"}
# a4t_pipeline: only through its `nets` feature (CI builds it without, LIBTORCH=/nonexistent).
TORCH_ALLOWED = {"a4t_nets", "a4t_pipeline", "a4t_cli"}


def crate_table(by_id, members) -> list:
    """The Markdown crate table, one row per workspace crate by layer, from Cargo metadata."""
    rows = [TABLE_HEADER, "|---|---|"]
    for name in sorted(members, key=lambda n: (LAYERS.get(n, 99), n)):
        desc = (by_id[members[name]].get("description") or "").strip()
        rows.append(f"| `{name}` | {desc} |")
    return rows


def table_errors(rows) -> list:
    """How ARCHITECTURE.md's crate table differs from `rows`."""
    lines = ARCHITECTURE.read_text(encoding="utf-8").splitlines()
    if TABLE_HEADER not in lines:
        return [f"{ARCHITECTURE.name}: no crate table (header {TABLE_HEADER!r})"]
    start = lines.index(TABLE_HEADER)
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    if lines[start:end] == rows:
        return []
    doc = {l.split("|")[1].strip() for l in lines[start + 2:end]}
    want = {r.split("|")[1].strip() for r in rows[2:]}
    differ = sorted(
        r.split("|")[1].strip() for r in rows[2:] if r not in lines[start:end]
    )
    missing = sorted(want - doc)
    extra = sorted(doc - want)
    return [
        f"{ARCHITECTURE.name}: the crate table is not the Cargo descriptions (rows that "
        f"differ: {', '.join(differ) or '-'}; missing: {', '.join(missing) or '-'}; "
        f"extra: {', '.join(extra) or '-'}); paste `python3 scripts/check_layers.py --table`"
    ]


def main() -> int:
    meta = json.loads(
        subprocess.check_output(["cargo", "metadata", "--format-version", "1"])
    )
    by_id = {p["id"]: p for p in meta["packages"]}
    members = {by_id[i]["name"]: i for i in meta["workspace_members"]}
    nodes = {n["id"]: n for n in meta["resolve"]["nodes"]}
    if "--table" in sys.argv[1:]:
        print("\n".join(crate_table(by_id, members)))
        return 0
    errors = table_errors(crate_table(by_id, members))
    for name, pid in sorted(members.items()):
        if name not in LAYERS:
            errors.append(f"{name}: not in scripts/check_layers.py LAYERS; give it a layer")
            continue
        # direct workspace dependencies (normal and build; dev-deps may reach sideways for tests)
        for dep in nodes[pid]["deps"]:
            kinds = {k["kind"] for k in dep["dep_kinds"]}
            dname = by_id[dep["pkg"]]["name"]
            if dname in LAYERS and kinds - {"dev"}:
                if LAYERS[dname] >= LAYERS[name]:
                    errors.append(f"{name} (layer {LAYERS[name]}) depends on {dname} (layer {LAYERS[dname]}): dependencies must point down")
        # transitive normal dependencies: no libtorch outside the allowed crates
        if name not in TORCH_ALLOWED:
            seen, stack = set(), [pid]
            while stack:
                cur = stack.pop()
                for dep in nodes[cur]["deps"]:
                    if {k["kind"] for k in dep["dep_kinds"]} - {"dev"} and dep["pkg"] not in seen:
                        seen.add(dep["pkg"])
                        stack.append(dep["pkg"])
            hit = sorted({by_id[p]["name"] for p in seen} & TORCH)
            if hit:
                errors.append(f"{name} pulls in {', '.join(hit)}: libtorch may reach only {sorted(TORCH_ALLOWED)}")
    for e in errors:
        print(f"check_layers: {e}", file=sys.stderr)
    if not errors:
        print(f"check_layers: {len(members)} crates, layering ok, crate table ok")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
