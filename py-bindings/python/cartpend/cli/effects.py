"""`cartpend effects`: the effect catalog with parameters, units and ranges."""

from __future__ import annotations

import argparse
import json

import cartpend

NAME = "effects"
HELP = "list the catalog of switchable effects, with their parameters, units and ranges"
DESCRIPTION = (
    "List every non-ideal effect of the rig model by catalog name (the names that profiles, "
    "the `effects=` keyword of the environments and ablations use), with its stage, summary "
    "and parameters (default, allowed range, unit)."
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("names", nargs="*", metavar="EFFECT", help="only these effects (default: all)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--profile", metavar="NAME_OR_PATH", help="also show whether each effect is on in this profile")


def _fmt(v: float) -> str:
    return f"{v:g}"


def run(args: argparse.Namespace) -> int:
    catalog = cartpend.effects()
    names = [e["name"] for e in catalog]
    for n in args.names:
        if n not in names:
            raise ValueError(f"unknown effect {n!r}; allowed: {', '.join(names)}")
    if args.names:
        catalog = [e for e in catalog if e["name"] in args.names]
    profile = cartpend.load_profile(args.profile) if args.profile else None
    if profile is not None:
        for e in catalog:
            e["on"] = profile.is_on(e["name"])
    if args.json:
        print(json.dumps(catalog, indent=2))
        return 0
    for e in catalog:
        state = ""
        if profile is not None:
            state = "  [on]" if e["on"] else "  [off]"
        print(f"{e['name']}  ({e['stage']}){state}")
        print(f"    {e['summary']}")
        for p in e["params"]:
            kind = "whole number " if p["integer"] else ""
            print(
                f"    {p['key']:<32} default {_fmt(p['default']):>9} {p['unit']:<10} "
                f"{kind}in [{_fmt(p['min'])}, {_fmt(p['max'])}]  {p['doc']}"
            )
    return 0
